"""The station transformation's report: the test, the parameters with
their units and standard deviations, the Helmert parameters with their
convention named, the correlations, and the residuals point by point."""

from __future__ import annotations

import math
from typing import Any, Dict, List

import numpy as np

from ..io import numbers
from ..units import ARCSEC
from . import figures
from .html import Page

#: A parameter's unit and how its value and sd are shown: translations in
#: mm, the rotation vector's sd in arcsec (it has no value of its own: a
#: perturbation about R), the scale's sd in ppm, the affine matrix plain.
UNITS = {"t": ("mm", 1.0), "w": ("arcsec", 1.0 / ARCSEC), "s": ("ppm", 1e6)}


def page(res: Dict[str, Any], title: str) -> Page:
    p = Page(title, res.get("provenance"))
    test = res.get("global_test")
    if test:
        low, high = (math.sqrt(test[k] / res["dof"]) for k in ("lower", "upper"))
        outcome = "passed" if test["passed"] else "FAILED"
        p.verdict(f"global test {outcome}: sigma0 {res['sigma0']:.3f}, expected {low:.3f} to {high:.3f} at "
                  f"{res['confidence']:.0%}", test["passed"])
    else:
        p.verdict(f"no global test (redundancy {res['dof']})", None)
    points = res["points"]
    p.fields([("model", res["model"]), ("method", res["method"]), ("points", len(points)),
              ("redundancy", res["dof"]), ("sigma0", res["sigma0"], "sigma0"),
              ("RMS residual (target)", res["rms_residual_mm"], "", "mm"),
              ("largest residual (target)", f"{res['largest_residual_mm']:.4f} mm ({res['largest_residual_id']})"
               if res["largest_residual_mm"] is not None else ""),
              ("scale", res["scale"]), ("solver", res["report"]),
              ("convention", "x_target = S x_source + T (S = scale times R for rigid and similarity)")])
    p.heading("Parameters")
    p.table([("name", "parameter", ""), ("value", "value", ""), ("sd", "standard deviation", ""),
             ("unit", "unit of the sd", "")], parameters(res))
    s, t = np.array(res["matrix"]).reshape(3, 3), res["translation"]
    p.heading("The 4x4 matrix (source to target, mm)")
    rows = [{"c1": s[r, 0], "c2": s[r, 1], "c3": s[r, 2], "c4": t[r]} for r in range(3)]
    rows.append({"c1": 0.0, "c2": 0.0, "c3": 0.0, "c4": 1.0})
    p.table([(f"c{k}", "", "") for k in range(1, 5)], rows)
    if "helmert" in res:
        p.heading("Helmert parameters")
        keys = [("tx_mm", "tx, mm", "mm"), ("ty_mm", "ty, mm", "mm"), ("tz_mm", "tz, mm", "mm"),
                ("rx_arcsec", "rx, arcsec", "arcsec"), ("ry_arcsec", "ry, arcsec", "arcsec"),
                ("rz_arcsec", "rz, arcsec", "arcsec"), ("ds_ppm", "ds, ppm", "ppm")]
        p.table([("convention", "convention", ""), ("rotation_order", "rotation", ""), *keys],
                [{"convention": c.replace("_", " "), **h} for c, h in res["helmert"].items()])
    p.heading("Correlations of the parameters")
    p.table([("name", "", ""), *[(n, n, "") for n in res["parameter_names"]]], correlations(res))
    p.heading("Figures")
    ids = list(points.column("id"))
    p.figure(*figures.residuals_per_point(ids, np.asarray(points.column("residual_target_mm"), float), "target"))
    p.figure(*figures.residuals_per_point(ids, np.asarray(points.column("residual_source_mm"), float), "source"))
    p.heading("Residuals (measured minus adjusted, mm)")
    rs, rt = (np.asarray(points.column(f"residual_{k}_mm"), float) for k in ("source", "target"))
    rows = [{"id": i, **{f"target_{a}": rt[k, j] for j, a in enumerate("xyz")},
             "target_norm": float(np.linalg.norm(rt[k])), **{f"source_{a}": rs[k, j] for j, a in enumerate("xyz")},
             "statistic": points.column("statistic")[k], "redundancy": points.column("redundancy")[k]}
            for k, i in enumerate(ids)]
    p.table([("id", "point", ""), *[(f"target_{a}", f"target {a}", "mm") for a in "xyz"],
             ("target_norm", "target |r|", "mm"), *[(f"source_{a}", f"source {a}", "mm") for a in "xyz"],
             ("statistic", "test statistic", ""), ("redundancy", "redundancy", "")], rows)
    if res.get("rejected"):
        p.heading("Rejected points")
        p.table([("id", "point", ""), ("round", "round", ""), ("misclosure_norm_mm", "misclosure, mm", "mm"),
                 ("reason", "reason", "")], res["rejected"])
    applied = res.get("applied")
    if applied is not None and len(applied):
        p.heading("Applied points (target frame)")
        rows = applied.rows() if hasattr(applied, "rows") else list(applied)
        p.table([(c, c.replace("_mm", ", mm"), "mm" if c.endswith("_mm") else "") for c in rows[0]], rows)
    for w in res.get("warnings", []):
        p.paragraph(f"warning: {w}")
    return p


def parameters(res: Dict[str, Any]) -> List[Dict[str, Any]]:
    """The parameters by name, with values where they have one (the
    rotation vector has none), their sds in their units."""
    from ..documents.transform import parameter_values

    out = []
    for name, value, sd in zip(res["parameter_names"], parameter_values(res), res["parameter_sd"]):
        plain = res["model"] == "affine" and name[0] == "s"
        unit, factor = ("", 1.0) if plain else UNITS.get(name[0], ("", 1.0))
        value = numbers.text(value, "", "mm" if unit == "mm" else "")
        out.append({"name": name, "value": value, "sd": numbers.text(sd * factor, "", unit), "unit": unit})
    return out


def correlations(res: Dict[str, Any]) -> List[Dict[str, Any]]:
    c = np.asarray(res["covariance"], float)
    sd = np.sqrt(np.diag(c))
    r = c / np.outer(np.where(sd > 0, sd, 1.0), np.where(sd > 0, sd, 1.0))
    names = res["parameter_names"]
    return [{"name": n, **{m: f"{r[i, j]:.3f}" for j, m in enumerate(names)}} for i, n in enumerate(names)]
