"""The network adjustment's report: the summary a surveyor reads first,
the observations most likely to blame, the figures, then the tables."""

from __future__ import annotations

from typing import Any, Dict, List, Tuple

from ..documents import network as document
from ..io import numbers
from . import figures
from .html import ROWS, Page

#: Normalised residuals listed (the results file has them all).
WORST = 20

STATION_COLUMNS = [("id", "station", ""), ("x_mm", "x, mm", "mm"), ("y_mm", "y, mm", "mm"), ("z_mm", "z, mm", "mm"),
                   ("sx_mm", "sx, mm", "mm"), ("sy_mm", "sy, mm", "mm"), ("sz_mm", "sz, mm", "mm"),
                   ("hz_orientation_deg", "hz orientation, deg", "deg"),
                   ("s_orientation_arcsec", "s orientation, arcsec", "arcsec"),
                   ("rx_deg", "rx, deg", "deg"), ("ry_deg", "ry, deg", "deg"), ("rz_deg", "rz, deg", "deg"),
                   ("scale", "scale", ""), ("s_scale_ppm", "s scale, ppm", "ppm"), ("readings", "readings", ""),
                   ("rms_w", "RMS w", "")]
POINT_COLUMNS = [("id", "point", ""), ("role", "role", ""), ("x_mm", "x, mm", "mm"), ("y_mm", "y, mm", "mm"),
                 ("z_mm", "z, mm", "mm"), ("sx_mm", "sx, mm", "mm"), ("sy_mm", "sy, mm", "mm"),
                 ("sz_mm", "sz, mm", "mm")]
BAR_COLUMNS = [("id", "scale bar", ""), ("use", "use", ""), ("length_mm", "length, mm", "mm"),
               ("adjusted_mm", "adjusted, mm", "mm"), ("error_mm", "error, mm", "mm"),
               ("sigma_mm", "sigma, mm", "mm"), ("w", "w", ""), ("passed", "passed", "")]


def present(columns: List[Tuple[str, str, str]], table: Any) -> List[Tuple[str, str, str]]:
    """Those of `columns` the table has (covariance = none: no sigmas;
    reliability = false: no w)."""
    return [c for c in columns if c[0] in table.columns]


def page(res: Dict[str, Any], title: str) -> Page:
    """The page of a network adjustment, or of a pre-analysis (a-priori
    precision: no residuals, so no test, no w and no histogram)."""
    s = res["summary"].record()
    planned = bool(s.get("pre_analysis"))
    p = Page(title, res.get("provenance"))
    if planned:
        p.verdict("pre-analysis: the precision the planned observations are expected to give, a priori (the "
                  "instruments' specifications taken as right)", None)
    else:
        p.verdict(document.verdict(s), s.get("global_test_passed"))
    obs = res["observations"]
    largest = document.largest_sigma(res["points"])
    critical = s.get("critical_w")  # (none with reliability = false)
    tested = [] if planned else [
        ("sigma0", s["sigma0"], "sigma0"),
        ("chi-square", f"{s['chi2']:.1f} in [{s['chi2_lower']:.1f}, {s['chi2_upper']:.1f}]"),
        ("confidence", f"{s['confidence']:.0%}"),
        *([("critical |w|", critical, "critical_w")] if critical is not None else []),
        ("solver", f"{s['termination']}, {s['iterations']} iterations")]
    sigma = ("not computed (covariance = none)" if not document.precise(res["points"])
             else "" if largest is None else f"{largest[0]:.4f} mm ({largest[2]} of {largest[1]})")
    p.fields([("stations", len(res["stations"])), ("points", len(res["points"])),
              ("observations", f"{len(obs)} rows, {s['observations']} components"), ("unknowns", s["unknowns"]),
              ("redundancy", s["dof"]), ("datum", s["datum"]), ("weighting", s["weighting"]),
              ("earth model", s["earth_model"]), *tested,
              ("largest point sigma", sigma), ("warnings", len(res.get("warnings", [])))])
    worst = [] if planned else document.largest_w(obs, WORST)
    if worst:
        p.heading("The observations most likely to blame" if not s["global_test_passed"]
                  else "The largest normalised residuals")
        rows = [{"station": st, "point": pt, "component": c, "residual": f"{numbers.text(r, '', u)} {u}", "w": w}
                for w, st, pt, c, r, u in worst]
        p.table([("station", "station", ""), ("point", "point", ""), ("component", "component", ""),
                 ("residual", "residual", ""), ("w", "w", "")], rows, flag=critical)
        p.paragraph(f"|w| beyond {critical:.2f} (the w-test's critical value) is highlighted.")
    for name, heading in (("variance_components", "Variance components"), ("rejected", "Rejected observations"),
                          ("downweighted", "Down-weighted observations (robust)")):
        if name in res and len(res[name]):
            table = res[name]
            p.heading(heading)
            p.table([(c, c, u) for c, u in zip(table.columns, table.units)], table.rows())
    chain = document.chainage(res["points"])
    precise = document.precise(res["points"])  # (the figures but the plan show sigmas, ellipses and w)
    shown = [*([lambda: figures.along_track(chain)] if len(chain) > 1 and precise else []),
             *([lambda: figures.plan(res["points"], res["stations"], s["confidence"], None if planned else obs)]
               if len(res["points"]) else []),
             *([lambda: figures.histogram(document.histogram(obs))] if document.tested(obs) else [])]
    if shown:
        p.heading("Figures")
    for figure in shown:
        p.figure(*figure())
    p.heading("Stations")
    p.table(present(STATION_COLUMNS, res["stations"]), res["stations"].rows())
    for name, heading in (("sets", "Direction sets"), ("scale_bars", "Scale bars"),
                          ("height_differences", "Height differences"),
                          ("coordinate_differences", "Coordinate differences"), ("angles", "Angles")):
        if name in res and len(res[name]):
            table = res[name]
            columns = (present(BAR_COLUMNS, table) if name == "scale_bars"
                       else [(c, c, u) for c, u in zip(table.columns, table.units)])
            p.heading(heading)
            p.table(columns, table.rows(), flag=critical)
    p.heading("Points")
    points = res["points"]
    p.table(present(POINT_COLUMNS, points), [points.at(i) for i in range(min(len(points), ROWS))], total=len(points))
    if res.get("warnings"):
        p.heading("Warnings")
        for w in res["warnings"]:
            p.paragraph(str(w))
    return p
