"""The transformation document (docs/datamodel.md, `metronet transform`):
from a validated document to the fit, and from the fit to the results object
and the results sheets."""

from __future__ import annotations

import math
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from .. import _core
from ..errors import InputError, Problem
from ..helmert import CONVENTIONS, Helmert
from ..io.schema import TRANSFORM
from ..io.tables import Document, Record, table_from_rows
from ..transform import TransformFit, covariance_from_sigma, fit_transform
from ..units import ARCSEC
from .network import with_warnings

#: The rotation matrix each Helmert convention states (the core's text).
ROTATION_ORDER = dict(_core.helmert_conventions())
SIGMA_COLUMNS = ("s_x_mm", "s_y_mm", "s_z_mm")


def _sigma(doc: Document, table: str, problems: List[Problem]) -> Optional[np.ndarray]:
    """Standard deviations of the means, s / sqrt(n), or None without s_* columns."""
    present = [c for c in SIGMA_COLUMNS if c in doc.columns[table]]
    if not present:
        return None
    if len(present) < 3:
        missing = [c for c in SIGMA_COLUMNS if c not in present]
        problems.append(Problem(f"give all of {', '.join(SIGMA_COLUMNS)} or none; missing {', '.join(missing)}",
                                file=doc.file, table=table))
        return None
    out = np.empty((len(doc.tables[table]), 3))
    for i, rec in enumerate(doc.tables[table]):
        n = rec.values.get("n") or 1
        for j, c in enumerate(SIGMA_COLUMNS):
            s = rec.values.get(c)
            if s is None:
                problems.append(doc.problem(table, rec, c, "empty; a standard deviation is needed for every point "
                                            "when the column is given"))
                s = math.nan
            out[i, j] = s / math.sqrt(n)
    return out


def _xyz(records: List[Record]) -> np.ndarray:
    return np.array([[r.values["x_mm"], r.values["y_mm"], r.values["z_mm"]] for r in records], dtype=float)


def _match(doc: Document, problems: List[Problem]) -> Tuple[List[Record], List[Record], List[int], List[int]]:
    """Common points in source order, and their row indices on each side."""
    src, tgt = doc.tables["source"], doc.tables["target"]
    tgt_index = {r.values["id"]: i for i, r in enumerate(tgt)}
    src_ids = {r.values["id"] for r in src}
    for table, records, other in (("source", src, tgt_index), ("target", tgt, src_ids)):
        for r in records:
            if r.values["id"] not in other:
                message = f"point '{r.values['id']}' has no match in the other table"
                problems.append(doc.problem(table, r, "id", message))
    si = [i for i, r in enumerate(src) if r.values["id"] in tgt_index]
    ti = [tgt_index[src[i].values["id"]] for i in si]
    return [src[i] for i in si], [tgt[i] for i in ti], si, ti


def run(doc: Document, model: Optional[str] = None, method: Optional[str] = None,
        snooping: Optional[bool] = None) -> Dict[str, Any]:
    """Fit the document's transformation; returns the results object."""
    problems: List[Problem] = []
    s = doc.resolved("transform", {"model": model, "method": method, "snooping": snooping})
    src, tgt, si, ti = _match(doc, problems)
    s_src, s_tgt = _sigma(doc, "source", problems), _sigma(doc, "target", problems)
    s_apply = _sigma(doc, "apply", problems) if doc.tables["apply"] else None
    if problems:
        raise InputError(f"{doc.file}: {len(problems)} problem(s) in the transform document", problems)
    fit = fit_transform(
        _xyz(src), _xyz(tgt), model=s["model"], method=s["method"],
        source_sigma=None if s_src is None else s_src[si],
        target_sigma=None if s_tgt is None else s_tgt[ti],
        max_iterations=s["max_iterations"], tolerance=s["tolerance"],
        snooping=s["snooping"], significance=s["significance"], max_rejections=s["max_rejections"],
        confidence=s["confidence"],
    )
    applied = []
    if doc.tables["apply"]:
        pts, cov = fit.apply(_xyz(doc.tables["apply"]), None if s_apply is None else covariance_from_sigma(s_apply))
        for rec, p, c in zip(doc.tables["apply"], pts, cov):
            sd = np.sqrt(np.diag(c))
            applied.append({"id": rec.values["id"], "x_mm": p[0], "y_mm": p[1], "z_mm": p[2],
                            "sx_mm": sd[0], "sy_mm": sd[1], "sz_mm": sd[2]})
    out = results(fit, [r.values["id"] for r in src], applied, s["confidence"])
    out["warnings"] = [str(w) for w in doc.warnings]
    if s["snooping"]:
        s_all, t_all = _xyz(src), _xyz(tgt)
        out["test"] = fit.test
        out["critical"] = fit.critical
        out["rejected"] = []
        for r in fit.rejected:
            # The rejected point's misclosure under the final transformation.
            m = t_all[r["index"]] - (fit.matrix @ s_all[r["index"]] + fit.translation)
            out["rejected"].append({"id": src[r["index"]].values["id"], "round": r["round"],
                                    "statistic": r["statistic"], "critical": r["critical"],
                                    "misclosure_mm": m.tolist(), "misclosure_norm_mm": float(np.linalg.norm(m)),
                                    "reason": f"{out['test']} statistic {r['statistic']:.2f} > {r['critical']:.2f} "
                                              f"(significance {s['significance']})"})
    return out


def results(fit: TransformFit, ids: List[str], applied: List[dict], confidence: float) -> Dict[str, Any]:
    """The results object of docs/datamodel.md, with the global test, the
    RMS and largest residual, and the Helmert parameters of a rigid or
    similarity fit in both conventions."""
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
        "points": [
            {"id": ids[k], "residual_source_mm": rs.tolist(), "residual_target_mm": rt.tolist(), "statistic": t,
             "redundancy": r}
            for k, rs, rt, t, r in zip(fit.kept, fit.residual_source, fit.residual_target, fit.point_statistic,
                                       fit.point_redundancy)
        ],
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


def sheets(res: Dict[str, Any]) -> list:
    """The results workbook's sheets: (name, table)."""
    test = res.get("global_test") or {}
    summary = with_warnings({
        **{k: res[k] for k in ("model", "method", "sigma0", "dof", "cost", "iterations", "termination", "converged",
                               "scale")},
        "chi2_lower": test.get("lower"), "chi2_upper": test.get("upper"), "global_test_passed": test.get("passed"),
        "confidence": res["confidence"], "rms_residual_mm": res["rms_residual_mm"],
        "largest_residual_mm": res["largest_residual_mm"], "largest_residual_id": res["largest_residual_id"]},
        res.get("warnings", []))
    s, t = np.array(res["matrix"]).reshape(3, 3), res["translation"]
    matrix = [{"row": f"row {r + 1}", "S_1": s[r, 0], "S_2": s[r, 1], "S_3": s[r, 2], "T_mm": t[r]} for r in range(3)]
    params = [{"name": n, "value": v, "sd": sd}
              for n, v, sd in zip(res["parameter_names"], _parameter_values(res), res["parameter_sd"])]
    axes = ("x", "y", "z")
    points = [{"id": p["id"], **{f"rs_{a}_mm": v for a, v in zip(axes, p["residual_source_mm"])},
               **{f"rt_{a}_mm": v for a, v in zip(axes, p["residual_target_mm"])},
               "rt_norm_mm": float(np.linalg.norm(p["residual_target_mm"])), "statistic": p["statistic"],
               "redundancy": p["redundancy"]} for p in res["points"]]
    out = [("Summary", summary), ("Matrix", table_from_rows("matrix", matrix)),
           ("Parameters", table_from_rows("parameters", params)), ("Points", table_from_rows("points", points))]
    if res.get("rejected"):
        rejected = [{"id": r["id"], "round": r["round"], "statistic": r["statistic"], "critical": r["critical"],
                     **{f"m_{a}_mm": v for a, v in zip(axes, r["misclosure_mm"])},
                     "m_norm_mm": r["misclosure_norm_mm"], "reason": r["reason"]} for r in res["rejected"]]
        out.append(("Rejected", table_from_rows("rejected", rejected)))
    if res["applied"]:
        out.append(("Applied", table_from_rows("applied", res["applied"])))
    if "helmert" in res:
        keys = ["tx_mm", "ty_mm", "tz_mm", "rx_arcsec", "ry_arcsec", "rz_arcsec", "ds_ppm"]
        out.append(("Helmert", table_from_rows("helmert", [{"convention": c, **{k: h[k] for k in keys}}
                                                           for c, h in res["helmert"].items()])))
    covariance = [{"parameter": n, **dict(zip(res["parameter_names"], row))}
                  for n, row in zip(res["parameter_names"], res["covariance"])]
    out.append(("Covariance", table_from_rows("covariance", covariance)))
    return out


def _parameter_values(res: Dict[str, Any]) -> List[float]:
    """The estimated values in the order of `parameter_names`; the rotation
    vector has no value of its own (it is a perturbation about R, whose
    standard deviations it carries), so its cells stay empty."""
    t = res["translation"]
    if res["model"] == "affine":
        return [*res["matrix"], *t]
    values = [*t, None, None, None]
    return values + [res["scale"]] if res["model"] == "similarity" else values


#: The schema this module reads.
SCHEMA = TRANSFORM
