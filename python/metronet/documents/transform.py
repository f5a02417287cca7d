"""The transformation document (docs/datamodel.md, `metronet transform`):
from a validated document to the fit, and from the fit to the results object
and the results sheets."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from .. import _core
from ..errors import InputError, Problem
from ..helmert import CONVENTIONS, Helmert
from ..io.schema import TRANSFORM
from ..io.tables import Document, RawDocument, RawTable, record, table_from_columns, table_from_rows
from ..transform import TransformFit, covariance_from_sigma, fit_transform
from ..units import ARCSEC
from .network import in_words, with_warnings

#: The rotation matrix each Helmert convention states (the core's text).
ROTATION_ORDER = dict(_core.helmert_conventions())
SIGMA_COLUMNS = ("s_x_mm", "s_y_mm", "s_z_mm")


#: A network's results give each point's standard deviations and covariances.
RESULT_SIGMAS = ("sx_mm", "sy_mm", "sz_mm")
RESULT_COVARIANCES = (("sxy_mm2", 0, 1), ("sxz_mm2", 0, 2), ("syz_mm2", 1, 2))


def _uncertainty(doc: Document, table: str, problems: List[Problem]) -> Optional[np.ndarray]:
    """A table's uncertainties: (N, 3) standard deviations of the means (s_*
    columns, over sqrt(n)), or those of a network's results (sx_mm ..), or
    (N, 3, 3) covariances where results also give sxy_mm2 ..; None without
    any (unit weights). Both kinds at once are refused."""
    t = doc.tables[table]
    readings = [c for c in (*SIGMA_COLUMNS, "n") if _filled(t, c)]
    results = [c for c in (*RESULT_SIGMAS, *(c for c, _, _ in RESULT_COVARIANCES)) if _filled(t, c)]
    if readings and results:
        problems.append(Problem(f"give the readings' scatter ({', '.join(readings)}) or a result's standard "
                                f"deviations ({', '.join(results)}), not both", file=doc.file, table=table))
        return None
    return _result_covariance(doc, table, problems) if results else _sigma(doc, table, problems)


def _filled(t: Any, column: str) -> bool:
    """Whether a table gives a column: present, with a value somewhere (a
    template's empty column is not given)."""
    return column in t and not np.all(np.isnan(np.asarray(t[column], float)))


def _result_covariance(doc: Document, table: str, problems: List[Problem]) -> Optional[np.ndarray]:
    """The standard deviations sx_mm .. (and covariances sxy_mm2 ..) of a
    network's results, every one given, the covariance positive
    semi-definite."""
    t = doc.tables[table]
    off = [c for c, _, _ in RESULT_COVARIANCES]
    for group in (RESULT_SIGMAS, off if any(_filled(t, c) for c in off) else ()):
        missing = [c for c in group if not _filled(t, c)]
        if missing:
            problems.append(Problem(f"give all of {', '.join(group)} or none; missing {', '.join(missing)}",
                                    file=doc.file, table=table))
            return None
    sd = np.column_stack([t[c] for c in RESULT_SIGMAS])
    cov = np.zeros((len(sd), 3, 3))
    cov[:, [0, 1, 2], [0, 1, 2]] = sd**2
    given = [c for c in off if _filled(t, c)]
    for c, i, j in RESULT_COVARIANCES if given else ():
        cov[:, i, j] = cov[:, j, i] = t[c]
    empty = np.zeros(len(sd), bool)
    for name in (*RESULT_SIGMAS, *given):
        for i in np.flatnonzero(np.isnan(np.asarray(t[name], float))):
            problems.append(doc.problem(table, int(i), name, "empty; every point needs it when the column is given"))
            empty[i] = True
    scale = np.maximum(np.trace(np.nan_to_num(cov), axis1=1, axis2=2), 1e-300)
    lowest = np.linalg.eigvalsh(np.nan_to_num(cov))[:, 0] / scale
    for i in np.flatnonzero((lowest < -1e-12) & ~empty):
        problems.append(doc.problem(table, int(i), given[0], "sx_mm .. and sxy_mm2 .. are not a covariance (not "
                                    "positive semi-definite)"))
    if empty.any():
        return None
    return cov if given else sd


def _sigma(doc: Document, table: str, problems: List[Problem]) -> Optional[np.ndarray]:
    """Standard deviations of the means, s / sqrt(n), or None without s_* columns."""
    t = doc.tables[table]
    present = [c for c in SIGMA_COLUMNS if c in t]
    if not present:
        return None
    if len(present) < 3:
        missing = [c for c in SIGMA_COLUMNS if c not in present]
        problems.append(Problem(f"give all of {', '.join(SIGMA_COLUMNS)} or none; missing {', '.join(missing)}",
                                file=doc.file, table=table))
        return None
    s = np.column_stack([t[c] for c in SIGMA_COLUMNS])
    for i, j in zip(*np.nonzero(np.isnan(s))):
        problems.append(doc.problem(table, int(i), SIGMA_COLUMNS[j], "empty; a standard deviation is needed for "
                                    "every point when the column is given"))
    if "n" not in t:
        return s
    n = np.nan_to_num(t["n"], nan=1.0)
    return s / np.sqrt(n)[:, None]


def with_nominal(raw: RawDocument, nominal: List[Tuple[str, np.ndarray]], source: str) -> RawDocument:
    """The measured document `raw` with its source table taken from the
    nominal points (of the CAD file `source`): those its target measured, by
    name, and the rest carried across as its apply table (when it has none
    of its own). A document that has a source table of its own, or whose
    target measured none of the points, is refused."""
    problems = []
    if "source" in raw.tables:
        problems.append(Problem(f"--nominal {source} gives the source points; the document has a table 'source' "
                                "too: remove one", file=raw.file, table="source"))
    target = raw.tables.get("target")
    measured = set() if target is None else {str(v) for v in target.columns.get("id", []) if v is not None}
    common = [(n, xyz) for n, xyz in nominal if n in measured]
    if target is not None and not common:
        problems.append(Problem(f"none of the {len(nominal)} points of {source} is measured here (by name)",
                                file=raw.file, table="target", column="id"))
    if problems:
        raise InputError(f"{raw.file}: the nominal points cannot be used", problems)

    def table(name: str, points) -> RawTable:
        xyz = np.array([p for _, p in points], float).reshape(-1, 3)
        return RawTable(name, {"id": [n for n, _ in points], "x_mm": xyz[:, 0], "y_mm": xyz[:, 1],
                               "z_mm": xyz[:, 2]}, np.arange(1, len(points) + 1), row_label="point")

    tables = {**raw.tables, "source": table("source", common)}
    rest = [(n, xyz) for n, xyz in nominal if n not in measured]
    if rest and "apply" not in raw.tables:
        tables["apply"] = table("apply", rest)
    return dataclasses.replace(raw, tables=tables)


def _given(side: str, u: Optional[np.ndarray]) -> Dict[str, Optional[np.ndarray]]:
    """fit_transform's keyword for one side's uncertainties: covariances
    (N, 3, 3) or standard deviations (N, 3)."""
    return {f"{side}_cov": u} if u is not None and u.ndim == 3 else {f"{side}_sigma": u}


def _xyz(doc: Document, table: str) -> np.ndarray:
    t = doc.tables[table]
    return np.column_stack([t["x_mm"], t["y_mm"], t["z_mm"]])


def _rows(a: Optional[np.ndarray], index: Optional[np.ndarray]) -> Optional[np.ndarray]:
    """The rows `index` of `a` (all of them for None)."""
    return a if a is None or index is None else a[index]


def _match(doc: Document, problems: List[Problem]) -> Tuple[Optional[np.ndarray], Optional[np.ndarray]]:
    """The common points' row indices on each side, in source order; None
    and None when both tables have the same points in the same order."""
    src, tgt = doc.tables["source"]["id"], doc.tables["target"]["id"]
    if src == tgt:  # as often
        return None, None
    tgt_index = {p: i for i, p in enumerate(tgt)}
    src_index = {p: i for i, p in enumerate(src)}
    for table, ids, other in (("source", src, tgt_index), ("target", tgt, src_index)):
        for i, p in enumerate(ids):
            if p not in other:
                problems.append(doc.problem(table, i, "id", f"point '{p}' has no match in the other table"))
    si = [i for i, p in enumerate(src) if p in tgt_index]
    return np.array(si, dtype=np.int64), np.array([tgt_index[src[i]] for i in si], dtype=np.int64)


def run(doc: Document, model: Optional[str] = None, method: Optional[str] = None,
        snooping: Optional[bool] = None, frames: Optional[Dict[str, Optional[str]]] = None) -> Dict[str, Any]:
    """Fit the document's transformation; returns the results object.
    `frames`: the names of the source and target frames (for CAD: the
    source is the CAD nominal, so its frame is the part's placement)."""
    frames = frames or {}
    problems: List[Problem] = []
    s = doc.resolved("transform", {"model": model, "method": method, "snooping": snooping})
    si, ti = _match(doc, problems)
    s_src, s_tgt = _uncertainty(doc, "source", problems), _uncertainty(doc, "target", problems)
    apply = doc.tables["apply"]
    s_apply = _uncertainty(doc, "apply", problems) if len(apply) else None
    if problems:
        raise InputError(f"{doc.file}: {len(problems)} problem(s) in the transform document", problems)
    s_all, t_all = _rows(_xyz(doc, "source"), si), _rows(_xyz(doc, "target"), ti)
    fit = fit_transform(
        s_all, t_all, model=s["model"], method=s["method"], **_given("source", _rows(s_src, si)),
        **_given("target", _rows(s_tgt, ti)),
        max_iterations=s["max_iterations"], tolerance=s["tolerance"],
        snooping=s["snooping"], significance=s["significance"], max_rejections=s["max_rejections"],
        confidence=s["confidence"],
    )
    applied: Any = []
    if len(apply):
        pts, cov = fit.apply(_xyz(doc, "apply"), None if s_apply is None else
                             s_apply if s_apply.ndim == 3 else covariance_from_sigma(s_apply))
        sd = np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
        applied = table_from_columns("applied", {"id": apply["id"], "x_mm": pts[:, 0], "y_mm": pts[:, 1],
                                                 "z_mm": pts[:, 2], "sx_mm": sd[:, 0], "sy_mm": sd[:, 1],
                                                 "sz_mm": sd[:, 2]})
    ids = doc.tables["source"]["id"]
    common = ids if si is None else [ids[i] for i in si]
    out = results(fit, common, applied, s["confidence"], s_all, t_all)
    out["frames"] = {"source": frames.get("source") or "source", "target": frames.get("target") or "target"}
    out["warnings"] = [str(w) for w in doc.warnings]
    if s["snooping"]:
        out["test"] = fit.test
        out["critical"] = fit.critical
        out["rejected"] = []
        for r in fit.rejected:
            # The rejected point's misclosure under the final transformation.
            m = t_all[r["index"]] - (fit.matrix @ s_all[r["index"]] + fit.translation)
            out["rejected"].append({"id": common[r["index"]], "round": r["round"],
                                    "statistic": r["statistic"], "critical": r["critical"],
                                    "misclosure_mm": m.tolist(), "misclosure_norm_mm": float(np.linalg.norm(m)),
                                    "reason": f"{out['test']} statistic {r['statistic']:.2f} > {r['critical']:.2f} "
                                              f"(significance {s['significance']})"})
    return out


def results(fit: TransformFit, ids: List[str], applied: Any, confidence: float, source: np.ndarray,
            target: np.ndarray) -> Dict[str, Any]:
    """The results object of docs/datamodel.md, with the global test, the
    RMS and largest residual, the Helmert parameters of a rigid or
    similarity fit in both conventions, and per point its target
    coordinates and its source coordinates carried into the target frame
    (`source`, `target`: the matched points, before any rejection)."""
    kept = np.asarray(fit.kept, dtype=np.int64)
    carried = source[kept] @ fit.matrix.T + fit.translation
    norms = np.linalg.norm(fit.residual_target, axis=1)
    worst = int(np.argmax(norms)) if len(norms) else 0
    out: Dict[str, Any] = {
        "model": fit.model,
        "method": fit.method,
        "matrix": fit.matrix.ravel().tolist(),
        "translation": fit.translation.tolist(),
        "scale": fit.scale,
        "rotation": None if fit.rotation is None else fit.rotation.ravel().tolist(),
        "sigma0": fit.sigma0,
        "dof": fit.dof,
        "cost": fit.cost,
        "iterations": fit.iterations,
        "termination": fit.termination,
        "converged": fit.converged,
        "report": fit.report["brief"],
        "global_test": fit.global_test,
        "confidence": confidence,
        "parameter_names": list(fit.transformation.parameter_names),
        "parameter_sd": np.sqrt(np.diag(fit.covariance)).tolist(),
        "covariance": fit.covariance.tolist(),
        "points": table_from_columns("points", {
            "id": [ids[k] for k in fit.kept], "target_mm": np.asarray(target[kept], dtype=float),
            "source_in_target_mm": carried, "residual_source_mm": np.asarray(fit.residual_source, dtype=float),
            "residual_target_mm": np.asarray(fit.residual_target, dtype=float),
            "statistic": np.array([math.nan if t is None else t for t in fit.point_statistic], dtype=float),
            "redundancy": np.asarray(fit.point_redundancy, dtype=float)}),
        "applied": applied,
        # The target residuals' 3-D RMS and the largest, with its point.
        "rms_residual_mm": float(np.sqrt(np.mean(norms**2))) if len(norms) else None,
        "largest_residual_mm": float(norms[worst]) if len(norms) else None,
        "largest_residual_id": ids[fit.kept[worst]] if len(norms) else None,
    }
    if fit.rotation is not None:
        out["helmert"] = {}
        for convention in CONVENTIONS:
            h = Helmert.inverse(fit.transformation, convention, exact=True)
            out["helmert"][convention] = {
                "tx_mm": h.translation[0], "ty_mm": h.translation[1], "tz_mm": h.translation[2],
                "rx_arcsec": h.rotation_rad[0] / ARCSEC, "ry_arcsec": h.rotation_rad[1] / ARCSEC,
                "rz_arcsec": h.rotation_rad[2] / ARCSEC, "ds_ppm": h.ds_ppm,
                "rotation_order": ROTATION_ORDER[convention],
            }
    return out


def verdict(res: Dict[str, Any]) -> Tuple[str, Optional[bool]]:
    """The global test in words, and its outcome (None: no test)."""
    test = res.get("global_test") or {}
    passed = test.get("passed")
    return in_words(passed, res["sigma0"], res["dof"], test.get("lower"), test.get("upper"), res["confidence"]), passed


#: How the fit maps the points, said once for sheets and reports.
CONVENTION = "x_target = S x_source + T (S = scale times R for rigid and similarity; residuals measured minus adjusted)"


def parameters(res: Dict[str, Any]) -> Dict[str, Any]:
    """The estimated parameters and their standard deviations in their
    units, by name: translations `tx_mm` with `s_tx_mm`; the rotation
    vector's sds `s_wx_arcsec` (it has no value of its own: a perturbation
    about R, whose angles the Helmert parameters give); the scale with
    `s_scale_ppm`; an affine fit's matrix entries `s11` .. with `s_s11` ..
    (no unit)."""
    out: Dict[str, Any] = {}
    for name, value, sd in zip(res["parameter_names"], parameter_values(res), res["parameter_sd"]):
        if name.startswith("t"):
            out[f"{name}_mm"], out[f"s_{name}_mm"] = value, sd
        elif name.startswith("w"):
            out[f"s_{name}_arcsec"] = sd / ARCSEC
        elif name == "s":
            out["scale"], out["s_scale_ppm"] = value, sd * 1e6
        else:
            out[name], out[f"s_{name}"] = value, sd
    return out


def correlations(res: Dict[str, Any]) -> List[Dict[str, Any]]:
    """The parameters' correlation matrix, row by row (a parameter of zero
    sd correlates with none)."""
    c = np.asarray(res["covariance"], float)
    sd = np.sqrt(np.diag(c))
    safe = np.where(sd > 0, sd, 1.0)
    r = c / np.outer(safe, safe)
    names = res["parameter_names"]
    return [{"parameter": n, **{m: float(r[i, j]) for j, m in enumerate(names)}} for i, n in enumerate(names)]


#: A Helmert sheet's columns, and each angle also in degrees.
HELMERT_KEYS = ("tx_mm", "ty_mm", "tz_mm", "rx_arcsec", "ry_arcsec", "rz_arcsec", "ds_ppm")


def helmert_rows(res: Dict[str, Any]) -> List[Dict[str, Any]]:
    return [{"convention": c.replace("_", " "), "rotation_order": h["rotation_order"],
             **{k: h[k] for k in HELMERT_KEYS},
             **{f"{a}_deg": h[f"{a}_arcsec"] * ARCSEC / math.pi * 180.0 for a in ("rx", "ry", "rz")}}
            for c, h in res["helmert"].items()]


def residual_columns(res: Dict[str, Any]) -> Dict[str, Any]:
    """The points' residuals by side and axis, clearly named
    (`res_target_x_mm` .., the target's 3-D norm), with each point's test
    statistic and redundancy."""
    p = res["points"]
    rs, rt = (np.asarray(p.column(f"residual_{k}_mm"), float) for k in ("source", "target"))
    return {"id": p.column("id"), **{f"res_target_{a}_mm": rt[:, k] for k, a in enumerate("xyz")},
            "res_target_norm_mm": np.linalg.norm(rt, axis=1),
            **{f"res_source_{a}_mm": rs[:, k] for k, a in enumerate("xyz")},
            "statistic": p.column("statistic"), "redundancy": p.column("redundancy")}


def sheets(res: Dict[str, Any]) -> list:
    """The results workbook's sheets: (name, table)."""
    test = res.get("global_test") or {}
    summary = with_warnings({
        "verdict": verdict(res)[0],
        **{k: res[k] for k in ("model", "method", "sigma0", "dof", "cost", "iterations", "termination", "converged",
                               "scale")},
        "chi2_lower": test.get("lower"), "chi2_upper": test.get("upper"), "global_test_passed": test.get("passed"),
        "confidence": res["confidence"], "rms_residual_mm": res["rms_residual_mm"],
        "largest_residual_mm": res["largest_residual_mm"], "largest_residual_id": res["largest_residual_id"],
        "convention": CONVENTION}, res)
    s, t = np.array(res["matrix"]).reshape(3, 3), res["translation"]
    matrix = [{"row": f"row {r + 1}", "S_1": s[r, 0], "S_2": s[r, 1], "S_3": s[r, 2], "T_mm": t[r]} for r in range(3)]
    matrix.append({"row": "row 4", "S_1": 0.0, "S_2": 0.0, "S_3": 0.0, "T_mm": 1.0})
    out = [("Summary", summary), ("Matrix", table_from_rows("matrix", matrix)),
           ("Parameters", record("parameters", parameters(res))),
           ("Points", table_from_columns("points", residual_columns(res)))]
    axes = ("x", "y", "z")
    if res.get("rejected"):
        rejected = [{"id": r["id"], "round": r["round"], "statistic": r["statistic"], "critical": r["critical"],
                     **{f"m_{a}_mm": v for a, v in zip(axes, r["misclosure_mm"])},
                     "m_norm_mm": r["misclosure_norm_mm"], "reason": r["reason"]} for r in res["rejected"]]
        out.append(("Rejected", table_from_rows("rejected", rejected)))
    if len(res["applied"]):
        out.append(("Applied", res["applied"]))
    if "helmert" in res:
        out.append(("Helmert", table_from_rows("helmert", helmert_rows(res))))
    out.append(("Correlation", table_from_rows("correlation", correlations(res))))
    return out


def charts(res: Dict[str, Any]) -> List[Dict[str, Any]]:
    """The results workbook's chart: the target residuals per point and
    axis."""
    return [{"title": "residuals of the target points", "type": "column", "x": ("Points", "id"),
             "y": [("Points", f"res_target_{a}_mm", a) for a in "xyz"], "x_title": "point", "y_title": "mm"}]


def parameter_values(res: Dict[str, Any]) -> List[Optional[float]]:
    """The estimated values in the order of `parameter_names`; the rotation
    vector has no value of its own (it is a perturbation about R, whose
    standard deviations it carries): None."""
    t = res["translation"]
    if res["model"] == "affine":
        return [*res["matrix"], *t]
    values = [*t, None, None, None]
    return values + [res["scale"]] if res["model"] == "similarity" else values


#: The schema this module reads.
SCHEMA = TRANSFORM
