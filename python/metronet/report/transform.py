"""The station transformation's report: the test, the parameters with
their units and standard deviations, the Helmert parameters with their
convention named, the correlations, and the residuals point by point."""

from __future__ import annotations

from typing import Any, Dict

import numpy as np

from ..documents import transform as document
from ..io.schema import unit_of
from . import figures
from .html import Page


def page(res: Dict[str, Any], title: str) -> Page:
    p = Page(title, res.get("provenance"))
    p.verdict(*document.verdict(res))
    points = res["points"]
    largest = res["largest_residual_mm"]
    p.fields([("model", res["model"]), ("method", res["method"]), ("points", len(points)),
              ("redundancy", res["dof"]), ("sigma0", res["sigma0"], "sigma0"),
              ("RMS residual (target), mm", res["rms_residual_mm"], "", "mm"),
              ("largest residual (target)", "" if largest is None else
               f"{largest:.4f} mm ({res['largest_residual_id']})"),
              ("solver", res["report"]), ("convention", document.CONVENTION)])
    p.heading("Parameters")
    p.fields([(name, value, name, unit_of(name)) for name, value in document.parameters(res).items()])
    s, t = np.array(res["matrix"]).reshape(3, 3), res["translation"]
    p.heading("The 4x4 matrix (source to target; T in mm)")
    rows = [{"S_1": s[r, 0], "S_2": s[r, 1], "S_3": s[r, 2], "T_mm": t[r]} for r in range(3)]
    rows.append({"S_1": 0.0, "S_2": 0.0, "S_3": 0.0, "T_mm": 1.0})
    p.table([(c, c, unit_of(c)) for c in ("S_1", "S_2", "S_3", "T_mm")], rows)
    if "helmert" in res:
        p.heading("Helmert parameters")
        keys = [*document.HELMERT_KEYS, "rx_deg", "ry_deg", "rz_deg"]
        p.table([("convention", "convention", ""), ("rotation_order", "rotation", ""),
                 *[(k, k, unit_of(k)) for k in keys]], document.helmert_rows(res))
    p.heading("Correlations of the parameters")
    names = res["parameter_names"]
    p.table([("parameter", "", "corr"), *[(n, n, "corr") for n in names]], document.correlations(res))
    p.heading("Figures")
    ids = list(points.column("id"))
    p.figure(*figures.residuals_per_point(ids, np.asarray(points.column("residual_target_mm"), float), "target"))
    p.figure(*figures.residuals_per_point(ids, np.asarray(points.column("residual_source_mm"), float), "source"))
    p.heading("Residuals (measured minus adjusted)")
    columns = document.residual_columns(res)
    rows = [{k: (v[i] if not isinstance(v, np.ndarray) else float(v[i])) for k, v in columns.items()}
            for i in range(len(ids))]
    p.table([(k, k, unit_of(k)) for k in columns], rows)
    if res.get("rejected"):
        p.heading("Rejected points")
        p.table([("id", "point", ""), ("round", "round", ""), ("misclosure_norm_mm", "misclosure, mm", "mm"),
                 ("reason", "reason", "")], res["rejected"])
    applied = res.get("applied")
    if applied is not None and len(applied):
        p.heading("Applied points (target frame)")
        rows = applied.rows() if hasattr(applied, "rows") else list(applied)
        p.table([(c, c, unit_of(c)) for c in rows[0]], rows)
    for w in res.get("warnings", []):
        p.paragraph(f"warning: {w}")
    return p
