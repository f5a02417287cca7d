"""The network document's results as a workbook (docs/datamodel.md): the
core's result tables as sheets, the histogram of the normalised residuals,
and the charts."""

from __future__ import annotations

import math
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from .. import _core
from ..io import numbers
from ..io.schema import unit_of

#: The sheets of a results workbook: (sheet, the results' table), in order.
SHEETS = (("Summary", "summary"), ("Points", "points"), ("Stations", "stations"), ("Observations", "observations"),
          ("ScaleBars", "scale_bars"), ("HeightDifferences", "height_differences"), ("Rejected", "rejected"),
          ("Downweighted", "downweighted"), ("VarianceComponents", "variance_components"),
          ("CoordinateDifferences", "coordinate_differences"), ("Sets", "sets"), ("Angles", "angles"))


def sheets(res: Dict[str, Any]) -> list:
    """The results workbook's sheets: (name, table); the Summary with the
    warnings."""
    summary = res["summary"].record()
    out = [("Summary", with_warnings({"verdict": verdict(summary), **summary, **findings(res, summary)}, res))]
    critical = summary.get("critical_w")
    out += [(sheet, res[name]) for sheet, name in SHEETS[1:3]]
    out.append(("Observations", components(res["observations"], critical)))
    out.append(("ScaleBars", res["scale_bars"]))
    if tested(res["observations"]):
        out.append(("Histogram", histogram(res["observations"])))
    out.append(("Chainage", chainage(res["points"])))
    out += [(sheet, res[name]) for sheet, name in SHEETS[5:] if name in res and len(res[name])]
    return out


#: The largest normalised residuals a Summary names.
NAMED = 10


def findings(res: Dict[str, Any], summary: Dict[str, Any]) -> Dict[str, Any]:
    """What a Summary adds to the core's: the largest point sigma and
    where, the scale bars beyond the critical value, the rejections, and
    the `NAMED` largest |w| ("station -> point component: w, residual"),
    named `largest_w_1` ..."""
    out: Dict[str, Any] = {}
    largest = largest_sigma(res["points"])
    if largest:
        out["largest_point_sigma_mm"], out["largest_point_sigma_at"] = largest[0], f"{largest[2]} of {largest[1]}"
    bars = res["scale_bars"]
    if len(bars) and "passed" in bars.columns:
        out["scale_bars"] = len(bars)
        out["scale_bars_failed"] = sum(1 for p in bars.column("passed") if p is False)
    if "rejected" in res:
        out["rejected"] = len(res["rejected"])
    if summary.get("dof"):
        for k, (w, station, point, component, residual, unit) in enumerate(largest_w(res["observations"], NAMED)):
            out[f"largest_w_{k + 1}"] = (f"{station} -> {point} {component}: w {w:+.2f}, residual "
                                         f"{numbers.text(residual, '', unit)} {unit}")
    return out


#: The components of readings in the order a row lists them, and whether
#: each is an angle.
COMPONENTS = (("hz", True), ("az", True), ("v", True), ("sd", False), ("hd", False), ("x", False), ("y", False),
              ("z", False))
#: An angle's value in degrees, its sigma, residual and MDB in arcsec; a
#: length's all in mm.
UNITS = {True: ("deg", "arcsec"), False: ("mm", "mm")}


def components(observations, critical: Optional[float]) -> Any:
    """The observations as JAG3D lists them: one row per reading component,
    in input order (each reading's hz, v, sd, hd, x, y, z): station,
    point, component, the value measured and adjusted, the a-priori sigma,
    the residual, the redundancy number, w, the MDB, its effect on the
    point (mm) and the test's decision: "passed", "FAILED" (|w| beyond the
    critical value) or "unchecked" (nothing checks it: no w). Angles and
    lengths have columns of their own (`measured_deg`, `measured_mm`, ...),
    so that every column holds one unit."""
    names = set(observations.columns)
    present = [(c, angle) for c, angle in COMPONENTS if f"measured_{c}_{UNITS[angle][0]}" in names]
    n = len(observations)

    def grid(name) -> np.ndarray:
        """The column `name(component, value unit, small unit)` of every
        present component side by side (NaN where a table lacks it)."""
        columns = [name(c, *UNITS[a]) for c, a in present]
        cols = [np.asarray(observations.column(c), float) if c in names else np.full(n, np.nan) for c in columns]
        return np.column_stack(cols) if cols else np.zeros((n, 0))

    sigma = grid(lambda c, v, a: f"sigma_{c}_{a}")
    at = np.nonzero(~np.isnan(sigma))
    angle = np.array([a for _, a in present], bool)[at[1]]
    measured, residual = grid(lambda c, v, a: f"measured_{c}_{v}")[at], grid(lambda c, v, a: f"res_{c}_{a}")[at]
    values = {"measured": measured, "adjusted": measured - np.where(angle, residual / 3600.0, residual),
              "sigma": sigma[at], "res": residual}
    columns: Dict[str, Any] = {
        "station": list(np.asarray(observations.column("station"), dtype=object)[at[0]]),
        "point": list(np.asarray(observations.column("point"), dtype=object)[at[0]]),
        "component": [present[k][0] for k in at[1]]}
    if "set" in names:  # the direction set of each hz
        sets = np.asarray(observations.column("set"), dtype=object)[at[0]]
        columns["set"] = [s if c == "hz" else None for s, c in zip(sets, columns["component"])]
    kinds = [a for a in (True, False) if (angle == a).any()]
    for name, value in values.items():
        for a in kinds:
            columns[f"{name}_{UNITS[a][0 if name in ('measured', 'adjusted') else 1]}"] = np.where(
                angle == a, value, np.nan)
    if not any(c.startswith("r_") for c in names):  # (reliability = false)
        return _core.Table("observations", columns, {c: unit_of(c) for c in columns})
    w = grid(lambda c, v, a: f"w_{c}")[at]
    columns["r"], columns["w"] = grid(lambda c, v, a: f"r_{c}")[at], w
    mdb = grid(lambda c, v, a: f"mdb_{c}_{a}")[at]
    for a in kinds:
        columns[f"mdb_{UNITS[a][1]}"] = np.where(angle == a, mdb, np.nan)
    columns["ext_mm"] = grid(lambda c, v, a: f"ext_{c}_mm")[at]
    limit = np.inf if critical is None else critical
    columns["test"] = ["unchecked" if np.isnan(x) else "FAILED" if abs(x) > limit else "passed" for x in w]
    return _core.Table("observations", columns, {c: unit_of(c) for c in columns})


def in_words(passed: Optional[bool], sigma0: float, dof: int, chi2_lower: float, chi2_upper: float,
             confidence: float) -> str:
    """A global test in words: its outcome, sigma0 and the interval it was
    expected in at the confidence (sqrt(chi2 bounds / dof)); or why there
    is none (the transformation's verdict too)."""
    if not dof or passed is None:
        return f"no global test (redundancy {dof})"
    low, high = math.sqrt(chi2_lower / dof), math.sqrt(chi2_upper / dof)
    return (f"global test {'passed' if passed else 'FAILED'}: sigma0 {sigma0:.3f}, expected {low:.3f} to "
            f"{high:.3f} at {confidence:.0%}")


def verdict(summary: Dict[str, Any]) -> str:
    """A network summary's global test in words (`in_words`)."""
    return in_words(summary.get("global_test_passed"), summary.get("sigma0"), summary.get("dof") or 0,
                    summary.get("chi2_lower"), summary.get("chi2_upper"), summary.get("confidence"))


def with_warnings(summary: Dict[str, Any], res: Dict[str, Any]) -> Any:
    """A summary record: the results' provenance (metronet's version, the
    input, when written) where they have one, the summary's fields, and
    every warning as a field of its own."""
    from ..io.tables import record

    warnings = res.get("warnings", [])
    return record("summary", {**res.get("provenance", {}), **summary,
                              **{f"warning_{k + 1}": w for k, w in enumerate(warnings)}})


def tested(observations) -> bool:
    """Whether the observations have normalised residuals (not a
    pre-analysis, nor an adjustment with reliability = false)."""
    return any(c.startswith("w_") for c in observations.columns)


def precise(points) -> bool:
    """Whether the points have standard deviations (not an adjustment with
    covariance = none)."""
    return "sx_mm" in points.columns


def histogram(observations) -> Any:
    """Counts of the normalised residuals in bins of 0.25, and the counts
    N(0, 1) would give (a table: w, count, expected)."""
    columns = [c for c in observations.columns if c.startswith("w_")]
    w = np.concatenate([observations.column(c) for c in columns]) if columns else np.zeros(0)
    w = w[~np.isnan(w)]
    edges = np.arange(-5.0, 5.01, 0.25)
    counts, _ = np.histogram(np.clip(w, -4.999, 4.999), edges)
    centres = (edges[:-1] + edges[1:]) / 2
    expected = len(w) * 0.25 * np.exp(-centres**2 / 2) / math.sqrt(2 * math.pi)
    return _core.Table("histogram", {"w": centres, "count": counts.astype(np.int64), "expected": expected})


def chainage(points) -> Any:
    """The markers (points of role marker) in order along the track, with
    their standard deviations: chainage is the distance along the markers'
    principal axis (the line their positions lie closest to), in metres, 0
    at the first; it runs the way the first marker of the table to the last
    does. A chord, not a curve's arc length: on a tunnel's bend it is the
    projection onto the line of best fit."""
    role = np.asarray(points.column("role"), dtype=object)
    keep = np.flatnonzero(role == "marker")
    xyz = np.column_stack([np.asarray(points.column(f"{a}_mm"), float)[keep] for a in "xyz"])
    xyz = xyz[:, ~np.all(np.isnan(xyz), axis=0)]  # a plan network has no heights
    along = np.zeros(len(keep))
    if len(keep) > 1:
        centred = xyz - xyz.mean(axis=0)
        direction = np.linalg.svd(centred, full_matrices=False)[2][0]
        along = centred @ direction
        if along[-1] < along[0]:
            along = -along
        along -= along.min()
    order = np.argsort(along, kind="stable")
    ids = np.asarray(points.column("id"), dtype=object)[keep][order]
    columns = {"id": list(ids), "chainage_m": along[order] / 1000.0}
    for c in ("sx_mm", "sy_mm", "sz_mm") if precise(points) else ():
        columns[c] = np.asarray(points.column(c), float)[keep][order]
    return _core.Table("chainage", columns)


def charts(res: Dict[str, Any]) -> List[Dict[str, Any]]:
    """The results workbook's charts: standard deviations of the markers by
    chainage (markers alone, no lines: a line would join points that are
    not neighbours) and the distribution of normalised residuals."""
    points = res["points"]
    given = [c for c in ("sx_mm", "sy_mm", "sz_mm")
             if precise(points) and not np.all(np.isnan(np.asarray(points.column(c), float)))]
    sd = {"title": "standard deviations of the markers along the track", "type": "markers",
          "x": ("Chainage", "chainage_m"), "y": [("Chainage", c, c) for c in given],
          "x_title": "chainage, m", "y_title": "mm"}
    w = {"title": "normalised residuals w", "type": "column", "x": ("Histogram", "w"),
         "y": [("Histogram", "count", "count"), ("Histogram", "expected", "N(0, 1)")], "x_title": "w",
         "y_title": "count"}
    return [chart for chart, shown in ((sd, given), (w, tested(res["observations"]))) if shown]


def largest_w(observations, count: int) -> List[Tuple[float, str, str, str, float, str]]:
    """The `count` largest |w| over every reading component, largest first:
    (w, station, point, component, residual, the residual's unit). One
    column at a time as an array, and only the rows shown as objects (a
    million-row table stays in the core)."""
    found = []
    for name in observations.columns:
        if not name.startswith("w_"):
            continue
        w = np.asarray(observations.column(name), float)
        magnitude = np.where(np.isnan(w), -1.0, np.abs(w))
        top = np.argpartition(-magnitude, min(count, len(w) - 1))[:count] if len(w) else []
        found += [(float(w[i]), int(i), name[2:]) for i in top if magnitude[i] >= 0]
    found.sort(key=lambda f: (-abs(f[0]), f[1]))
    out = []
    for w, i, component in found[:count]:
        row = observations.at(i)
        residual = next(c for c in row if c.startswith(f"res_{component}_"))
        out.append((w, row["station"], row["point"], component, row[residual], residual.rsplit("_", 1)[1]))
    return out


def largest_sigma(points) -> Optional[Tuple[float, str, str]]:
    """The largest of the points' sx, sy, sz: (mm, point, axis), or None."""
    if not precise(points):
        return None
    sd = np.column_stack([np.asarray(points.column(f"s{a}_mm"), float) for a in "xyz"])
    if not sd.size or np.all(np.isnan(sd)):
        return None
    i, k = np.unravel_index(np.nanargmax(sd), sd.shape)
    return float(sd[i, k]), points.at(int(i))["id"], f"s{'xyz'[k]}"
