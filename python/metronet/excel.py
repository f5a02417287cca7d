"""Excel workbooks (openpyxl): one sheet per table, row 1 the field names,
one record per row below; the `settings` sheet has columns `key`, `value`.
Rows are numbered as the spreadsheet numbers them."""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any, Iterable, List, Optional, Sequence, Tuple

from .errors import InputError
from .tables import RawDocument, RawTable

#: A sheet to write: name, header, rows, and optional number formats per column.
Sheet = Tuple[str, Sequence[str], Iterable[Sequence[Any]]]


def _open(path: Path):
    import openpyxl
    from openpyxl.utils.exceptions import InvalidFileException

    try:
        return openpyxl.load_workbook(path, read_only=True, data_only=True)
    except (InvalidFileException, zipfile.BadZipFile, KeyError, OSError) as e:
        raise InputError(f"{path}: not a readable .xlsx workbook ({type(e).__name__}: {e})") from None


def _is_empty(values: Sequence[Any]) -> bool:
    return all(v is None or (isinstance(v, str) and v.strip() == "") for v in values)


def read(path: Path) -> RawDocument:
    wb = _open(path)
    try:
        tables, settings = {}, {}
        for ws in wb.worksheets:
            rows = ws.iter_rows(values_only=True)
            header_row = next(rows, None)
            header = [str(h).strip() if h is not None else "" for h in (header_row or ())]
            body: List[tuple] = []
            for number, values in enumerate(rows, start=2):
                if _is_empty(values):
                    continue
                body.append((number, {h: v for h, v in zip(header, values) if h}))
            name = ws.title.strip()
            if name.lower() == "settings":
                for number, rec in body:
                    key = rec.get("key")
                    if key is not None and str(key).strip():
                        settings[str(key).strip()] = (number, rec.get("value"))
            else:
                tables[name] = RawTable(name, [h for h in header if h], body)
        return RawDocument(str(path), tables, settings)
    finally:
        wb.close()


def write(path: Path, sheets: Sequence[Sheet], formats: Optional[dict] = None, widths: int = 14) -> None:
    """Write sheets with a bold header row; `formats` maps a header name to a
    number format, e.g. {"x_mm": "0.0000"}."""
    import openpyxl
    from openpyxl.styles import Font

    formats = formats or {}
    wb = openpyxl.Workbook()
    wb.remove(wb.active)
    bold = Font(bold=True)
    for name, header, rows in sheets:
        ws = wb.create_sheet(name)
        ws.append(list(header))
        for cell in ws[1]:
            cell.font = bold
        for row in rows:
            ws.append([None if isinstance(v, float) and v != v else v for v in row])
        for j, h in enumerate(header, start=1):
            letter = openpyxl.utils.get_column_letter(j)
            ws.column_dimensions[letter].width = max(widths, len(str(h)) + 2)
            fmt = formats.get(h)
            if fmt:
                for (cell,) in ws.iter_rows(min_row=2, min_col=j, max_col=j):
                    cell.number_format = fmt
        ws.freeze_panes = "A2"
    wb.save(path)
