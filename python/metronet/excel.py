"""Excel workbooks: one sheet per table, row 1 the field names, one record
per row below; the `settings` sheet has columns `key`, `value`. Rows are
numbered as the spreadsheet numbers them.

Reading uses calamine (python-calamine; about 9x faster than openpyxl's
read-only mode on a 100 000-row sheet, bench/excel_bench.py); writing
results uses rust_xlsxwriter in constant-memory mode, through the binding
(`_core.write_workbook`; about 4x faster than XlsxWriter, which is by the
same author, on the same workbook); this module decides the layout.
Templates, which need data validation and comments, are written with openpyxl
(templates.py)."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

from .errors import InputError, Problem
from .tables import RawDocument, RawTable

#: A sheet to write: name, header, rows.
Sheet = Tuple[str, Sequence[str], Iterable[Sequence[Any]]]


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


#: Number formats by the unit in a column's name.
FORMATS = (("_mm", "0.0000"), ("_deg", "0.000000"), ("_arcsec", "0.00"), ("_ppm", "0.000"), ("_px", "0.00"))


def _format_for(name: str) -> Optional[str]:
    if name.startswith(("w_", "r_")) or name in ("w", "sigma0", "redundancy"):
        return "0.00"
    for suffix, fmt in FORMATS:
        if name.endswith(suffix) or f"{suffix}_" in name:
            return fmt
    return None


def write(path: Path, sheets: Sequence[Sheet], charts: Optional[Sequence[Dict[str, Any]]] = None,
          flag: float = 3.0) -> None:
    """Write sheets with a bold, frozen header row, number formats by unit, and
    cells of normalised residuals beyond `flag` highlighted. `charts`: a list
    of {"sheet", "title", "x": (sheet, column), "y": [(sheet, column, name)], "type", "x_title",
    "y_title"} scatter or column charts placed on a sheet "Charts". Cells:
    None empty, numbers, text, NaN as #NUM!; a list or dict as its text."""
    from . import _core

    specs, sizes = [], {}
    for name, header, rows in sheets:
        header = [str(h) for h in header]
        rows = rows if isinstance(rows, list) else list(rows)
        flagged = [j for j, h in enumerate(header) if h == "w" or h.startswith("w_")]
        specs.append((name, header, rows, [_format_for(h) for h in header],
                      [float(max(12, len(h) + 2)) for h in header], flagged))
        sizes[name] = (header, len(rows))

    def column(sheet: str, col: str) -> Tuple[str, int, int, int]:
        header, n = sizes[sheet]
        return (sheet, 1, header.index(col), max(n, 1))

    chart_specs = [(spec.get("type", "scatter"), spec["title"], spec.get("x_title", spec["x"][1]),
                    spec.get("y_title", ""),
                    [(label, column(*spec["x"]), column(ys, yc)) for ys, yc, label in spec["y"]])
                   for spec in charts or []]
    _core.write_workbook(str(path), specs, chart_specs, float(flag))
