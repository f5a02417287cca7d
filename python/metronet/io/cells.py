"""What a workbook's sheets hold beyond the values calamine reads, found in
their XML: cells holding Excel's error values (which calamine reads as
empty), formula cells without a cached value, rows hidden by the user or by
an AutoFilter, and the used range (a stray cell far from the table makes
the range, and any reader's grid, enormous). An .xlsx sheet's XML is read
once, as is an .ods file's content."""

from __future__ import annotations

import re
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

#: Excel's error values, as a cell shows them.
ERRORS = ("#NULL!", "#DIV/0!", "#VALUE!", "#REF!", "#NAME?", "#NUM!", "#N/A", "#GETTING_DATA", "#SPILL!", "#CALC!")

#: A sheet whose used range spans more cells than this is searched for
#: cells far from the table.
LARGE_RANGE = 20_000_000


@dataclass
class SheetCells:
    """Cells of one sheet, by (row, column): rows from 1, columns from 0."""

    errors: List[Tuple[int, int, str]] = field(default_factory=list)
    formulas: List[Tuple[int, int, str]] = field(default_factory=list)
    hidden_rows: List[int] = field(default_factory=list)
    #: cells far outside the table (row, column)
    stray: List[Tuple[int, int]] = field(default_factory=list)
    #: the used range's extent (rows, columns) when it is enormous
    extent: Optional[Tuple[int, int]] = None
    #: why the sheet's part of the archive cannot be read (damaged data)
    damaged: Optional[str] = None


def column_index(letters: str) -> int:
    n = 0
    for ch in letters:
        n = n * 26 + ord(ch) - 64
    return n - 1


def column_letters(index: int) -> str:
    out = ""
    index += 1
    while index:
        index, r = divmod(index - 1, 26)
        out = chr(65 + r) + out
    return out


def cell_name(row: int, column: int) -> str:
    return f"{column_letters(column)}{row}"


_TAG = re.compile(rb"<(sheet|Relationship)\b([^>]*)>")
_ATTR = re.compile(rb'([\w:]+)="([^"]*)"')
_DIMENSION = re.compile(rb'<dimension ref="(?:[A-Z]+\d+:)?([A-Z]+)(\d+)"')
# A formula cell whose value is missing or empty: <f>..</f> then </c>, <v/> or <v></v>.
_FORMULA_CELL = re.compile(rb'<c r="([A-Z]+)(\d+)"[^>]*>\s*<f[^>/]*>(.*?)</f>\s*(?:<v\s*/>|<v>\s*</v>)?\s*</c>', re.S)
_ERROR_CELL = re.compile(rb'<c r="([A-Z]+)(\d+)"[^>]*\bt="e"[^>]*>.*?<v>([^<]*)</v>', re.S)
_HIDDEN_ROW = re.compile(rb'<row r="(\d+)"[^>]*\bhidden="(?:1|true)"')
_CELL_REF = re.compile(rb'<c r="([A-Z]+)(\d+)"')


def _xlsx_sheets(z: zipfile.ZipFile) -> List[Tuple[str, str]]:
    """(sheet name, part) of every sheet of an .xlsx archive."""
    sheets, rels = [], {}
    for xml in (z.read("xl/workbook.xml"), z.read("xl/_rels/workbook.xml.rels")):
        for tag, attrs in _TAG.findall(xml):
            a = dict(_ATTR.findall(attrs))
            if tag == b"sheet":
                sheets.append((a.get(b"name", b"").decode(), a.get(b"r:id", b"").decode()))
            else:
                rels[a.get(b"Id", b"").decode()] = a.get(b"Target", b"").decode()
    out = []
    for name, rid in sheets:
        target = rels.get(rid, "").lstrip("/")
        out.append((name, target if target.startswith("xl/") else "xl/" + target))
    return out


def _far(cells: List[Tuple[int, int]]) -> List[Tuple[int, int]]:
    """The cells (row, column) far outside the block most of them fill."""
    if not cells:
        return []
    rows = sorted(r for r, _ in cells)
    cols = sorted(c for _, c in cells)
    # The table proper: where 99 % of the cells are, with room to spare.
    row_limit = 2 * rows[int(0.99 * (len(rows) - 1))] + 100
    col_limit = 2 * cols[int(0.99 * (len(cols) - 1))] + 20
    return [(r, c) for r, c in cells if r > row_limit or c > col_limit]


def scan_xlsx(path: Path) -> Dict[str, SheetCells]:
    """Every sheet's error cells, formulas without values, hidden rows and
    stray cells, or why its data is damaged (an unreadable archive gives
    nothing: calamine reports it)."""
    out: Dict[str, SheetCells] = {}
    try:
        with zipfile.ZipFile(path) as z:
            for name, part in _xlsx_sheets(z):
                s = out[name] = SheetCells()
                try:
                    xml = z.read(part)
                except (zlib.error, zipfile.BadZipFile, EOFError) as e:
                    s.damaged = str(e)
                    continue
                if b"<f" in xml:
                    s.formulas = [(int(r), column_index(c.decode()), f.decode(errors="replace"))
                                  for c, r, f in _FORMULA_CELL.findall(xml)]
                if b't="e"' in xml:
                    s.errors = [(int(r), column_index(c.decode()), v.decode(errors="replace"))
                                for c, r, v in _ERROR_CELL.findall(xml)]
                if b"hidden=" in xml:
                    s.hidden_rows = [int(r) for r in _HIDDEN_ROW.findall(xml)]
                dim = _DIMENSION.search(xml[:4096])
                if dim:
                    rows, cols = int(dim.group(2)), column_index(dim.group(1).decode()) + 1
                    if rows * cols > LARGE_RANGE:
                        s.extent = (rows, cols)
                        s.stray = _far([(int(r), column_index(c.decode())) for c, r in _CELL_REF.findall(xml)])
    except (KeyError, zipfile.BadZipFile, OSError, ValueError):
        return {}
    return out




# The elements of an .ods sheet that place its cells: a table, a row, a cell.
_ODS_ELEMENT = re.compile(rb"<table:(table|table-row|table-cell|covered-table-cell)(?=[\s/>])([^>]*)>")
_ODS_NAME = re.compile(rb'table:name="([^"]*)"')
_ODS_ROWS = re.compile(rb'table:number-rows-repeated="(\d+)"')
_ODS_COLUMNS = re.compile(rb'table:number-columns-repeated="(\d+)"')


def scan_ods(path: Path) -> Dict[str, SheetCells]:
    """Every sheet's hidden rows (collapsed or filtered) and stray cells of
    an .ods file, its content read once (an unreadable archive gives
    nothing: calamine reports it)."""
    try:
        with zipfile.ZipFile(path) as z:
            content = z.read("content.xml")
    except (KeyError, zipfile.BadZipFile, OSError, zlib.error, EOFError):
        return {}
    out: Dict[str, SheetCells] = {}
    sheet, used, row, col, repeat = SheetCells(), [], 0, 0, 1

    def close() -> None:
        if used:
            rows, cols = max(r for r, _ in used), max(c for _, c in used) + 1
            if rows * cols > LARGE_RANGE:
                sheet.extent, sheet.stray = (rows, cols), _far(used)

    for m in _ODS_ELEMENT.finditer(content):
        tag, attrs = m.group(1), m.group(2)
        if tag == b"table":
            close()
            name = _ODS_NAME.search(attrs)
            sheet, used, row, repeat = SheetCells(), [], 0, 1
            out[name.group(1).decode() if name else ""] = sheet
        elif tag == b"table-row":
            row, col = row + repeat, 0  # (the previous row's repeat)
            n = _ODS_ROWS.search(attrs)
            repeat = int(n.group(1)) if n else 1
            if b"table:visibility=" in attrs and b'table:visibility="visible"' not in attrs:
                sheet.hidden_rows.extend(range(row, row + min(repeat, 1000)))
        else:
            n = _ODS_COLUMNS.search(attrs)
            span = int(n.group(1)) if n else 1
            if b"office:value-type=" in attrs:
                used.append((row, col))
                if span > 1 or repeat > 1:  # a block of repeated cells or rows: its far corner too
                    used.append((row + repeat - 1, col + span - 1))
            col += span
    close()
    return out


def kind_of(path: Path) -> Optional[str]:
    """What a workbook file is by its content: "xlsx", "ods", "encrypted"
    (an OLE compound file: a password-protected workbook, or an old .xls),
    or None."""
    try:
        with open(path, "rb") as f:
            head = f.read(8)
        if head.startswith(b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1"):
            return "encrypted"
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            if "mimetype" in names and z.read("mimetype").startswith(b"application/vnd.oasis.opendocument"):
                return "ods"
            if "xl/workbook.xml" in names:
                return "xlsx"
    except (OSError, zipfile.BadZipFile, KeyError):
        return None
    return None
