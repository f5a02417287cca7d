"""Excel templates generated from the document schemas: one sheet per table
with the field names in row 1 and a comment on each header cell, data
validation for choices and ranges, a settings sheet, an instructions sheet,
and example rows. `tools/make_templates.py` writes them into the package
(`metronet/templates/`, shipped as package data); `metronet template`
copies the shipped file."""

from __future__ import annotations

import shutil
import textwrap
from pathlib import Path
from typing import Dict, List, Sequence

from .schema import DOCUMENTS, DocumentSchema, unit_of

#: Where the package keeps its templates.
PACKAGED = Path(__file__).resolve().parent.parent / "templates"

#: The command that runs each kind of document.
COMMANDS = {"network": "adjust", "transform": "transform", "pose": "pose"}

#: [LiZhaoLin2015] Table 2: the means of ten noisy readings of six points in
#: two tracker stations (mm), a real-sized example for the transform template.
#: The paper states 0.1 mm noise per reading, but its means scatter about
#: Table 1's truth by 0.28 mm rms, so the example gives 0.3 mm per coordinate
#: for the mean (n = 1); see docs/wtls-study.md.
TRANSFORM_EXAMPLE = {
    "source": [
        ["P1", -835.4850, -4201.5846, 1448.5866, 0.3, 0.3, 0.3, 1],
        ["P2", 8.3769, -4188.6381, 3185.1369, 0.3, 0.3, 0.3, 1],
        ["P3", 334.8923, -4123.4475, -405.8580, 0.3, 0.3, 0.3, 1],
        ["P4", -3695.7332, 2071.4112, -2410.9217, 0.3, 0.3, 0.3, 1],
        ["P5", -1792.6840, -877.2722, -1839.4431, 0.3, 0.3, 0.3, 1],
        ["P6", -2697.2191, -4147.8692, -4235.0361, 0.3, 0.3, 0.3, 1],
    ],
    "target": [
        ["P1", 4040.1742, -6224.9985, 1410.4729, 0.3, 0.3, 0.3, 1],
        ["P2", 4639.6189, -5635.5582, 3149.3005, 0.3, 0.3, 0.3, 1],
        ["P3", 4822.6126, -5345.1069, -441.2007, 0.3, 0.3, 0.3, 1],
        ["P4", -2389.1854, -3704.2450, -2425.9327, 0.3, 0.3, 0.3, 1],
        ["P5", 1031.2572, -4495.5881, -1863.8116, 0.3, 0.3, 0.3, 1],
        ["P6", 2658.5051, -7459.0041, -4275.3458, 0.3, 0.3, 0.3, 1],
    ],
    "apply": [["Q1", -1000.0, -2000.0, 500.0, 0.3, 0.3, 0.3, 1]],
}

#: The resolution instruments record readings with: a total station 0.1"
#: and 0.01 mm, a laser tracker 0.01" and 0.001 mm (degrees as 1/36000 of a
#: degree for 0.1"); the standard deviations of the repeats to three digits.
RESOLUTION = {"total_station": {"deg": 1 / 36000, "mm": 0.01}, "laser_tracker": {"deg": 1 / 360000, "mm": 0.001},
              "generic": {"deg": 1 / 360000, "mm": 0.001}}


def _recorded(row: Dict, kind: str) -> Dict:
    """An observation row as an instrument of `kind` records it."""
    out = {}
    for name, v in row.items():
        step = RESOLUTION[kind].get(unit_of(name)) if isinstance(v, float) else None
        if name.startswith("s_") and isinstance(v, float):
            v = float(f"{v:.3g}")
        elif step:
            v = round(round(v / step) * step, 10)
        out[name] = v
    return out


def _examples(kind: str) -> Dict[str, List]:
    """Example rows: the transformation example above; for networks and laser
    targets a small simulated survey (deterministic, its readings rounded as
    instruments record them; the total station reads clockwise, as total
    stations do), so that a filled template runs as it is."""
    if kind == "transform":
        return TRANSFORM_EXAMPLE
    if kind == "network":
        from ..simulate import rocket_sled

        doc = rocket_sled(markers=40, seed=1)
        clockwise = {i["id"] for i in doc["instruments"] if i["kind"] == "total_station"}
        for i in doc["instruments"]:
            if i["id"] in clockwise:
                i["hz_direction"] = "cw"
        stations = {s["id"] for s in doc["stations"] if s["instrument"] in clockwise}
        kinds = {i["id"]: i["kind"] for i in doc["instruments"]}
        kind_of = {s["id"]: kinds[s["instrument"]] for s in doc["stations"]}
        for o in doc["observations"]:
            if o["station"] in stations and o.get("hz_deg") is not None:
                o["hz_deg"] = (-o["hz_deg"]) % 360.0
        doc["observations"] = [_recorded(o, kind_of[o["station"]]) for o in doc["observations"]]
    else:
        from ..simulate import laser_target

        doc = laser_target(poses=4, seed=1)
        # A coarser grid keeps the template short (every 80 px).
        doc["calibration"] = [r for r in doc["calibration"] if r["x_px"] % 80 == 0 and r["y_px"] % 80 == 0]
    return {name: rows for name, rows in doc.items() if name not in ("settings", "truth", "truth_stations")}


def _shown(value) -> str:
    """A setting's default as a user writes it."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return str(value).lower()
    return str(value)


def build(schema: DocumentSchema, examples: Dict[str, List[Sequence]]):
    """The template workbook for `schema` (an openpyxl Workbook)."""
    import openpyxl
    from openpyxl.comments import Comment
    from openpyxl.styles import Font
    from openpyxl.worksheet.datavalidation import DataValidation

    wb = openpyxl.Workbook()
    info = wb.active
    info.title = "instructions"
    lines = [
        f"metronet {schema.kind} document",
        *textwrap.wrap(schema.note, 110),
        "",
        "One sheet per table. Row 1 holds the field names: keep them, add rows below. "
        "Unknown columns are kept and ignored. Empty rows are skipped.",
        f"Run: metronet {COMMANDS[schema.kind]} THIS_FILE.xlsx  (results go to THIS_FILE-results.xlsx)",
        "",
        "Tables:",
    ]
    for t in schema.tables:
        lines.append(f"  {t.name}{'' if t.required else ' (optional)'}: {t.help}")
        for c in t.columns:
            lines.append(f"      {c.name}{' (required)' if c.required else ''}: {c.help}")
    lines += ["", "Settings (sheet 'settings', columns key and value):"]
    lines += [f"  {s.key} (default {_shown(s.default)}): {s.help}" for s in schema.settings]
    for i, line in enumerate(lines, start=1):
        info.cell(row=i, column=1, value=line)
    info["A1"].font = Font(bold=True, size=14)
    # A taller first row, so that the title does not run into the line below.
    info.row_dimensions[1].height = 24
    info.column_dimensions["A"].width = 120

    bold = Font(bold=True)
    for t in schema.tables:
        ws = wb.create_sheet(t.name)
        shown = [c for c in t.columns if c.template]
        for j, c in enumerate(shown, start=1):
            cell = ws.cell(row=1, column=j, value=c.name)
            cell.font = bold
            cell.comment = Comment(c.help + (" (required)" if c.required else ""), "metronet")
            ws.column_dimensions[cell.column_letter].width = max(12, len(c.name) + 4)
            rng = f"{cell.column_letter}2:{cell.column_letter}100000"
            r = c.range
            if c.kind in ("number", "int") and r.words():
                low, high = (r.low if r.low > -1e12 else -1e12), (r.high if r.high < 1e12 else 1e12)
                dv = DataValidation(type="decimal" if c.kind == "number" else "whole", operator="between",
                                    formula1=f"{low:g}", formula2=f"{high:g}", allow_blank=True,
                                    showErrorMessage=True, error=f"{c.name} must be {r.words()}")
            elif c.kind == "number":
                dv = DataValidation(type="decimal", operator="between", formula1="-1E+12", formula2="1E+12",
                                    allow_blank=True, showErrorMessage=True, error=f"{c.name} must be a number")
            elif c.kind in ("choice", "bool"):
                choices = c.choices if c.kind == "choice" else ("true", "false")
                dv = DataValidation(type="list", formula1='"' + ",".join(choices) + '"', allow_blank=True,
                                    showErrorMessage=True, error=f"{c.name}: one of {', '.join(choices)}")
            else:
                continue
            ws.add_data_validation(dv)
            dv.add(rng)
        names = [c.name for c in shown]
        for row in examples.get(t.name, []):
            ws.append([row.get(n) for n in names] if isinstance(row, dict) else list(row))
        ws.freeze_panes = "A2"

    ws = wb.create_sheet("settings")
    ws.append(["key", "value", "meaning"])
    for cell in ws[1]:
        cell.font = bold
    for s in schema.settings:
        ws.append([s.key, s.default if not isinstance(s.default, bool) else str(s.default).lower(), s.help])
    for i, s in enumerate(schema.settings, start=2):
        choices = s.choices or (("true", "false") if s.kind == "bool" else ())
        if choices:
            dv = DataValidation(type="list", formula1='"' + ",".join(choices) + '"', allow_blank=True,
                                showErrorMessage=True, error=f"{s.key}: one of {', '.join(choices)}")
            ws.add_data_validation(dv)
            dv.add(f"B{i}")
    ws.column_dimensions["A"].width = 18
    ws.column_dimensions["B"].width = 14
    ws.column_dimensions["C"].width = 90
    return wb


def write(kind: str, path: Path) -> None:
    """Build the template of `kind` and save it to `path` (tools/make_templates.py)."""
    build(DOCUMENTS[kind], _examples(kind)).save(path)


def copy(kind: str, path: Path) -> None:
    """The shipped template of `kind`, copied to `path`."""
    shutil.copyfile(PACKAGED / f"{kind}.xlsx", path)
