"""The laser-target report: the camera offset used (or calibrated), the
attitude along the readings with its bands, and the poses."""

from __future__ import annotations

from typing import Any, Dict

from ..documents import pose as document
from . import figures
from .html import Page

POSE_COLUMNS = [("id", "reading", ""), ("yaw_deg", "yaw, deg", "deg"), ("s_yaw_deg", "s yaw, deg", "deg"),
                ("pitch_deg", "pitch, deg", "deg"), ("s_pitch_deg", "s pitch, deg", "deg"),
                ("roll_deg", "roll, deg", "deg"), ("s_roll_deg", "s roll, deg", "deg"),
                ("x_mm", "x, mm", "mm"), ("y_mm", "y, mm", "mm"), ("z_mm", "z, mm", "mm")]


def page(res: Dict[str, Any], title: str) -> Page:
    p = Page(title, res.get("provenance"))
    readings = res["readings"]
    fields = [("readings", len(readings)), ("delta_alpha, deg", res["delta_alpha_deg"], "", "deg"),
              ("s delta_alpha, deg", res["s_delta_alpha_deg"], "", "deg")]
    c = res.get("calibration")
    if c:
        fields += [("calibrated from", f"{len(c['readings'])} readings"),
                   ("prism offset, mm", c["prism_offset_mm"], "", "mm"), ("calibration sigma0", c["sigma0"], "sigma0")]
    p.fields(fields)
    if readings:
        p.heading("Figures")
        p.figure(*figures.attitude(document.bands(readings)))
    p.heading("Poses")
    p.table(POSE_COLUMNS, readings)
    for w in res.get("warnings", []):
        p.paragraph(f"warning: {w}")
    return p
