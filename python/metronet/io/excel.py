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

from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from ..errors import InputError, Problem
from . import cells, numbers
from .tables import RawDocument, RawTable

#: A sheet to write: its name and table (`_core.Table`; a record is written
#: as key and value columns).
Sheet = Tuple[str, Any]


def _is_empty(values: Sequence[Any]) -> bool:
    return all(v is None or (isinstance(v, str) and v.strip() == "") for v in values)


def _cell(v: Any) -> Any:
    return None if isinstance(v, str) and v == "" else v


def _rows_list(rows: List[int]) -> str:
    shown = ", ".join(str(r) for r in rows[:8])
    return shown + (f" and {len(rows) - 8} more" if len(rows) > 8 else "")


def read(path: Path) -> RawDocument:
    """The cells of every sheet of an .xlsx or .ods workbook (whatever its
    suffix says), with their rows as the spreadsheet numbers them; header
    names and sheet names read case-insensitively. Refused, every problem
    located: an unreadable, encrypted or corrupt file or sheet, two columns
    of one name, Excel's error values, formulas without a cached value, a
    cell far from the table. Rows hidden by the user or an AutoFilter are
    used, with a warning."""
    from python_calamine import CalamineWorkbook

    kind = cells.kind_of(path)
    if kind == "encrypted":
        raise InputError(f"{path}: a password-protected workbook (or an old .xls file): save it as .xlsx or .ods "
                         "without a password")
    if kind is None:
        raise InputError(f"{path}: not a readable .xlsx workbook (nor .ods: either is a zip archive of a "
                         "spreadsheet, and this file is not)")
    warnings: List[Problem] = []
    if kind == "ods" and path.suffix.lower() != ".ods":
        warnings.append(Problem(f"an OpenDocument spreadsheet named {path.suffix}: read as .ods", file=str(path)))
    scan = cells.scan_xlsx(path) if kind == "xlsx" else cells.scan_ods(path)
    stray = {name: _stray(path, name, sc) for name, sc in scan.items() if sc.stray}
    problems: List[Problem] = []
    tables: Dict[str, RawTable] = {}
    settings: Dict[str, tuple] = {}
    try:
        with open(path, "rb") as f:
            wb = CalamineWorkbook.from_filelike(f)
            names = list(wb.sheet_names)
            for name in names:
                sc = scan.get(name, cells.SheetCells())
                where = dict(file=str(path), table=name.strip())
                if sc.damaged:
                    problems.append(Problem(f"the sheet's data is damaged ({sc.damaged}); open the workbook in "
                                            "Excel or LibreOffice to repair it, or use a backup", **where))
                    continue
                if name in stray:
                    problems.append(stray[name])
                    continue
                try:
                    grid = wb.get_sheet_by_name(name).to_python(skip_empty_area=False)
                except Exception as e:  # calamine's own errors for a corrupt sheet
                    problems.append(Problem(f"the sheet cannot be read ({type(e).__name__}: {e})", **where))
                    continue
                _sheet(path, name.strip(), grid, sc, problems, warnings, tables, settings)
    except InputError:
        raise
    except Exception as e:  # calamine raises its own error types for every kind of unreadable file
        if stray:  # (too many cells to open the file at all)
            raise InputError(f"{path}: {len(stray)} problem(s) in the workbook", list(stray.values())) from None
        raise InputError(f"{path}: not a readable .{kind} {'workbook' if kind == 'xlsx' else 'spreadsheet'} "
                         f"({type(e).__name__}: {e})") from None
    if problems:
        raise InputError(f"{path}: {len(problems)} problem(s) in the workbook", problems)
    return RawDocument(str(path), tables, settings, warnings=warnings, sheets=[n.strip() for n in names])


def _stray(path: Path, name: str, sc: cells.SheetCells) -> Problem:
    refs = ", ".join(cells.cell_name(r, c) for r, c in sc.stray[:5])
    rows, cols = sc.extent or (0, 0)
    return Problem(f"the sheet's used range runs to {cells.cell_name(rows, cols - 1)} because of cells far from the "
                   f"table ({refs}{' and more' if len(sc.stray) > 5 else ''}); delete them", file=str(path),
                   table=name.strip())


def _sheet(path: Path, title: str, grid: List[List[Any]], sc: cells.SheetCells, problems: List[Problem],
           warnings: List[Problem], tables: Dict[str, RawTable], settings: Dict[str, tuple]) -> None:
    """One sheet's header and rows into `tables` (or `settings`)."""
    where = dict(file=str(path), table=title)
    raw_header = grid[0] if grid else []
    header = [str(h).strip().lower() if h not in (None, "") else "" for h in raw_header]
    first: Dict[str, int] = {}
    for j, h in enumerate(header):
        if not h:
            continue
        if h in first:
            problems.append(Problem(f"columns {cells.column_letters(first[h])} and {cells.column_letters(j)} are "
                                    f"both named '{h}'", row=1, **where))
        else:
            first[h] = j
    settings_sheet = title.lower() == "settings"

    def cell(r: int, c: int, message: str) -> None:
        """A problem of the cell at row r, column c, named by its header (and
        on the settings sheet by its setting)."""
        key = grid[r - 1][0] if settings_sheet and r - 1 < len(grid) and grid[r - 1] else None
        problems.append(Problem(f"setting '{key}': {message}" if key not in (None, "") else message, row=r,
                                column=header[c] if c < len(header) and header[c] else cells.column_letters(c),
                                **where))

    for r, c, formula in sc.formulas:
        cell(r, c, f"formula ={formula} without a cached value: the file was written by a program and never opened "
                   "in a spreadsheet; open and save it in Excel or LibreOffice, or type the values")
    for r, c, value in sc.errors:
        cell(r, c, f"the cell holds Excel's error {value} ({cells.cell_name(r, c)})")
    body: List[tuple] = []
    for number, values in enumerate(grid[1:], start=2):
        values = [_cell(v) for v in values]
        if _is_empty(values):
            continue
        for j, v in enumerate(values):
            if isinstance(v, str) and v.strip() in cells.ERRORS:
                cell(number, j, f"the cell holds Excel's error {v.strip()} ({cells.cell_name(number, j)})")
        body.append((number, {h: v for h, v in zip(header, values) if h}))
    hidden = [r for r in sc.hidden_rows if r > 1]
    if hidden:
        warnings.append(Problem(f"rows {_rows_list(hidden)} are hidden (by the user or an AutoFilter); they are "
                                "used", **where))
    if title.lower() == "settings":
        if body and not {"key", "value"} <= set(header):
            found = ", ".join(h for h in header if h) or "none"
            problems.append(Problem(f"the settings sheet needs the columns key and value in row 1 (found {found})",
                                    row=1, **where))
            return
        for number, rec in body:
            key = rec.get("key")
            if key is not None and str(key).strip():
                key = str(key).strip()
                if key.lower() in (k.lower() for k in settings):
                    problems.append(Problem(f"setting '{key}' is given twice", row=number, column="key", **where))
                    continue
                settings[key] = (number, rec.get("value"))
        return
    columns = {h: [values.get(h) for _, values in body] for h in first}
    tables[title.lower()] = RawTable(title, columns, [number for number, _ in body],
                                     preview=[list(r) for r in grid[1:11]])


def _field_format(name: str, unit: str, value: Any) -> Optional[str]:
    """A record field's value format: by name and unit as a column's, whole
    numbers as such, other numbers plain; text and truth values none."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    if isinstance(value, int):
        return "0"
    return numbers.excel_format(name, unit) or numbers.PLAIN_EXCEL


def _column_formats(table) -> List[Optional[str]]:
    """Each header column's number format: by name and unit; else whole
    numbers as such and other numbers plain (no column of numbers in
    General); text none."""
    kinds = {}
    for name in table.columns:
        values = table.column(name)
        kinds[name] = values.dtype.kind if hasattr(values, "dtype") else ""
    out = []
    for h, u in zip(table.header, table.header_units):
        # A list column's header is name_1, name_2, ...
        base = h if h in kinds else h.rsplit("_", 1)[0]
        kind = kinds.get(base, "")
        plain = "0" if kind in ("i", "u") else numbers.PLAIN_EXCEL if kind == "f" else None
        out.append(numbers.excel_format(h, u) or plain)
    return out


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
            fields = table.record()
            formats = [_field_format(c, u, fields[c]) for c, u in zip(table.columns, table.units)]
            text = [len(str(v)) for v in fields.values() if isinstance(v, str)]
            widths = [float(max([12] + [len(c) + 2 for c in table.columns])), float(min(80, max([16] + text)))]
            flagged: List[int] = []
        else:
            header = table.header
            formats = _column_formats(table)
            widths = [float(max(12, len(h) + 2)) for h in header]
            flagged = [j for j, h in enumerate(header) if _flagged(h)]
        specs.append((name, table, record, formats, widths, flagged))
    chart_specs = [(spec.get("type", "scatter"), spec["title"], spec.get("x_title", spec["x"][1]),
                    spec.get("y_title", ""), [(label, tuple(spec["x"]), (ys, yc)) for ys, yc, label in spec["y"]])
                   for spec in charts or []]
    _core.write_workbook(str(path), specs, chart_specs, float(flag))
