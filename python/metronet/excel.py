"""Excel workbooks: one sheet per table, row 1 the field names, one record
per row below; the `settings` sheet has columns `key`, `value`. Rows are
numbered as the spreadsheet numbers them.

Reading uses calamine (python-calamine; about 9x faster than openpyxl's
read-only mode on a 100 000-row sheet, bench/excel_bench.py); writing results
uses XlsxWriter in constant-memory mode (about 2x faster than openpyxl's
write-only mode). Templates, which need data validation and comments, are
written with openpyxl (templates.py)."""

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
    "y_title"} scatter or column charts placed on a sheet "Charts"."""
    import xlsxwriter

    # Ids are not links: without the URL check on every text cell.
    wb = xlsxwriter.Workbook(str(path), {"constant_memory": True, "nan_inf_to_errors": True, "strings_to_urls": False})
    bold = wb.add_format({"bold": True})
    flagged = wb.add_format({"bg_color": "#FFC7CE", "font_color": "#9C0006"})
    formats: Dict[str, Any] = {}
    sizes: Dict[str, Tuple[List[str], int]] = {}
    for name, header, rows in sheets:
        ws = wb.add_worksheet(name)
        header = list(header)
        ws.write_row(0, 0, header, bold)
        ws.freeze_panes(1, 0)
        n = 0
        for n, row in enumerate(rows, start=1):
            try:
                ws.write_row(n, 0, row)
            except TypeError:  # a list or dict in a cell: written as its text
                ws.write_row(n, 0, [v if not isinstance(v, (list, dict)) else str(v) for v in row])
        for j, h in enumerate(header):
            fmt = _format_for(str(h))
            if fmt and fmt not in formats:
                formats[fmt] = wb.add_format({"num_format": fmt})
            ws.set_column(j, j, max(12, len(str(h)) + 2), formats.get(fmt) if fmt else None)
            if str(h) == "w" or str(h).startswith("w_"):
                ws.conditional_format(1, j, max(n, 1), j, {"type": "cell", "criteria": "not between",
                                                             "minimum": -flag, "maximum": flag, "format": flagged})
        sizes[name] = (header, n)
    if charts:
        ws = wb.add_worksheet("Charts")
        for k, spec in enumerate(charts):
            chart = wb.add_chart({"type": spec.get("type", "scatter")})
            xs, xc = spec["x"]
            x_header, x_rows = sizes[xs]
            for ys, yc, label in spec["y"]:
                y_header, y_rows = sizes[ys]
                chart.add_series({"name": label, "categories": [xs, 1, x_header.index(xc), x_rows, x_header.index(xc)],
                                  "values": [ys, 1, y_header.index(yc), y_rows, y_header.index(yc)],
                                  "marker": {"type": "none"} if spec.get("type", "scatter") == "scatter" else {},
                                  "line": {"width": 1.0}})
            chart.set_title({"name": spec["title"]})
            chart.set_x_axis({"name": spec.get("x_title", xc)})
            chart.set_y_axis({"name": spec.get("y_title", "")})
            chart.set_size({"width": 900, "height": 380})
            ws.insert_chart(k * 20, 0, chart)
    wb.close()
