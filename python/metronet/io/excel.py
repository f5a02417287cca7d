"""Excel workbooks: one sheet per table, row 1 the field names, one record
per row below; the `settings` sheet has columns `key`, `value`. Rows are
numbered as the spreadsheet numbers them.

Reading uses calamine (python-calamine; about 9x faster than openpyxl's
read-only mode on a 100 000-row sheet, bench/excel_bench.py); writing
results uses rust_xlsxwriter in constant-memory mode (metronet-io, through
`_core.write_workbook`; about 4x faster than XlsxWriter, which is by the
same author, on the same workbook), taking the core's tables as they are;
this module decides the layout. Templates, which need data validation and
comments, are written with openpyxl (templates.py)."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from ..errors import InputError, Problem
from .tables import RawDocument, RawTable

#: A sheet to write: its name and table (`_core.Table`; a record is written
#: as key and value columns).
Sheet = Tuple[str, Any]


def _is_empty(values: Sequence[Any]) -> bool:
    return all(v is None or (isinstance(v, str) and v.strip() == "") for v in values)


def _cell(v: Any) -> Any:
    return None if isinstance(v, str) and v == "" else v


def read(path: Path) -> RawDocument:
    from python_calamine import CalamineWorkbook

    try:
        wb = CalamineWorkbook.from_path(str(path))
    except Exception as e:  # calamine raises its own error types for every kind of unreadable file
        raise InputError(f"{path}: not a readable .xlsx workbook ({type(e).__name__}: {e}); a protected or "
                         "encrypted workbook must be saved without a password") from None
    problems = _formulas_without_values(path)
    if problems:
        raise InputError(f"{path}: {len(problems)} formula cell(s) without a cached value: the file was written by "
                         "a program and never opened in a spreadsheet; open and save it in Excel or LibreOffice, or "
                         "type the values", problems)
    tables, settings = {}, {}
    for name in wb.sheet_names:
        rows = wb.get_sheet_by_name(name).to_python(skip_empty_area=False)
        header = [str(h).strip() if h not in (None, "") else "" for h in (rows[0] if rows else [])]
        body: List[tuple] = []
        for number, values in enumerate(rows[1:], start=2):
            values = [_cell(v) for v in values]
            if _is_empty(values):
                continue
            body.append((number, {h: v for h, v in zip(header, values) if h}))
        title = name.strip()
        if title.lower() == "settings":
            for number, rec in body:
                key = rec.get("key")
                if key is not None and str(key).strip():
                    settings[str(key).strip()] = (number, rec.get("value"))
        else:
            tables[title] = RawTable(title, [h for h in header if h], body)
    return RawDocument(str(path), tables, settings)


# A formula cell whose value is missing or empty: <f>..</f> then </c>, <v/> or <v></v>.
_FORMULA_CELL = re.compile(rb'<c r="([A-Z]+)(\d+)"[^>]*>\s*<f[^>/]*>(.*?)</f>\s*(?:<v\s*/>|<v>\s*</v>)?\s*</c>', re.S)
_TAG = re.compile(rb"<(sheet|Relationship)\b([^>]*)>")
_ATTR = re.compile(rb'([\w:]+)="([^"]*)"')


def _formulas_without_values(path: Path) -> List[Problem]:
    """Formula cells with no cached value, located; a sheet's cells are only
    scanned if it holds a formula at all."""
    out: List[Problem] = []
    try:
        with zipfile.ZipFile(path) as z:
            sheets, rels = [], {}
            for xml in (z.read("xl/workbook.xml"), z.read("xl/_rels/workbook.xml.rels")):
                for tag, attrs in _TAG.findall(xml):
                    a = dict(_ATTR.findall(attrs))
                    if tag == b"sheet":
                        sheets.append((a.get(b"name", b"").decode(), a.get(b"r:id", b"").decode()))
                    else:
                        rels[a.get(b"Id", b"").decode()] = a.get(b"Target", b"").decode()
            for sheet, rid in sheets:
                target = rels.get(rid, "").lstrip("/")
                xml = z.read(target if target.startswith("xl/") else "xl/" + target)
                if b"<f" not in xml:
                    continue
                for col, row, formula in _FORMULA_CELL.findall(xml):
                    out.append(Problem(f"formula ={formula.decode(errors='replace')} without a cached value",
                                       file=str(path), table=sheet, row=int(row), column=col.decode()))
    except (KeyError, zipfile.BadZipFile, OSError):
        return []
    return out


#: Number formats by a column's unit.
FORMATS = {"mm": "0.0000", "deg": "0.000000", "arcsec": "0.00", "ppm": "0.000", "px": "0.00"}


def _format_for(name: str, unit: str) -> Optional[str]:
    if name.startswith(("w_", "r_")) or name in ("w", "sigma0", "redundancy"):
        return "0.00"
    return FORMATS.get(unit)


def _flagged(name: str) -> bool:
    return name == "w" or name.startswith("w_")


def write(path: Path, sheets: Sequence[Sheet], charts: Optional[Sequence[Dict[str, Any]]] = None,
          flag: float = 3.0) -> None:
    """Write sheets of tables with a bold, frozen header row, number formats
    by unit, and cells of normalised residuals beyond `flag` highlighted.
    `charts`: a list of {"title", "x": (sheet, column), "y": [(sheet,
    column, name)], "type", "x_title", "y_title"} scatter or column charts
    placed on a sheet "Charts"."""
    from .. import _core

    specs = []
    for name, table in sheets:
        record = table.shape == "record"
        if record:
            header, formats = ["key", "value"], [None, None]
            widths = [float(max([12] + [len(c) + 2 for c in table.columns])), 16.0]
            flagged: List[int] = []
        else:
            header = table.header
            formats = [_format_for(h, u) for h, u in zip(header, table.header_units)]
            widths = [float(max(12, len(h) + 2)) for h in header]
            flagged = [j for j, h in enumerate(header) if _flagged(h)]
        specs.append((name, table, record, formats, widths, flagged))
    chart_specs = [(spec.get("type", "scatter"), spec["title"], spec.get("x_title", spec["x"][1]),
                    spec.get("y_title", ""), [(label, tuple(spec["x"]), (ys, yc)) for ys, yc, label in spec["y"]])
                   for spec in charts or []]
    _core.write_workbook(str(path), specs, chart_specs, float(flag))
