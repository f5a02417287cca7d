"""Validation of documents read from any file kind against their schema.

A reader (`jsonfile`, `excel`) yields `RawTable`s: for each table, the
header and the rows as cell values with the row number a user sees (the
spreadsheet row, or the record number in a JSON list). `validate` converts
every cell to its column's kind and range, reports every problem with file,
table, row and column in one pass, and raises `InputError` if there is any.
What a document means beyond its cells (references, defaults and ranges of
settings) is the core's to check; `Document.locate` gives the core's
problems (table, row index) their place in the file."""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import re
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from .. import _core
from ..errors import InputError, Problem
from .schema import Column, DocumentSchema, Range, Setting, Table, unit_of


@dataclass
class RawTable:
    name: str
    #: each column's cells by its name in lower case, in the file's order: a
    #: float array (NaN: empty) when the reader has only numbers, else a list
    #: (None: empty)
    columns: Dict[str, Any]
    #: each row's number as the user sees it
    rows: Sequence[int]
    #: how rows are counted in messages: "row" (spreadsheet) or "record" (JSON)
    row_label: str = "row"
    #: a sheet's rows 2 to 11 as they are (to find a header below row 1)
    preview: List[List[Any]] = field(default_factory=list)
    #: the columns whose cells are all None or text with no space around
    #: it, as the reader found (nothing to convert for a text column)
    clean: Set[str] = field(default_factory=set)

    @property
    def header(self) -> List[str]:
        return list(self.columns)

    def dicts(self) -> List[Dict[str, Any]]:
        """Each row's cells by column, as read."""
        cols = [(c, v.tolist() if isinstance(v, np.ndarray) else v) for c, v in self.columns.items()]
        return [{c: v[i] for c, v in cols} for i in range(len(self.rows))]


@dataclass
class RawDocument:
    file: str
    #: by the table's name in lower case
    tables: Dict[str, RawTable]
    #: key -> (row number, raw value)
    settings: Dict[str, tuple] = field(default_factory=dict)
    #: how the settings' rows are counted in messages
    settings_row_label: str = "row"
    #: how the tables' rows are counted in messages ("row" or "record")
    row_label: str = "row"
    #: what was read but looks suspicious, located
    warnings: List[Problem] = field(default_factory=list)
    #: the sheets (or keys) the file has, as it names them
    sheets: List[str] = field(default_factory=list)


@dataclass
class Record:
    """One row of a validated table: its number in the file, its values."""

    row: int
    values: Dict[str, Any]


@dataclass
class Columns:
    """A validated table, by column: numbers (and whole numbers) as float
    arrays (NaN: empty), text, flags and choices as lists (None: empty);
    only the columns the document has. `rows`: each row's number in the
    file."""

    name: str
    rows: np.ndarray
    values: Dict[str, Any]
    kinds: Dict[str, str]

    def __len__(self) -> int:
        return len(self.rows)

    def __contains__(self, column: str) -> bool:
        return column in self.values

    def __getitem__(self, column: str) -> Any:
        return self.values[column]

    def numbers(self, column: str, default: float = math.nan) -> np.ndarray:
        """A number column, `default` throughout if the table has none."""
        v = self.values.get(column)
        return np.full(len(self), default) if v is None else v

    def record(self, i: int) -> Record:
        def cell(column: str, v: Any) -> Any:
            if self.kinds[column] in ("number", "int"):
                x = v[i]
                return None if math.isnan(x) else int(x) if self.kinds[column] == "int" else float(x)
            return v[i]

        return Record(int(self.rows[i]), {c: cell(c, v) for c, v in self.values.items()})

    def records(self) -> List[Record]:
        return [self.record(i) for i in range(len(self))]


@dataclass(frozen=True)
class Given:
    """A setting as the document gives it: key, value (of its kind), row."""

    key: str
    value: Any
    row: Optional[int]


#: The table name problems of keyword arguments carry.
ARGUMENTS = "arguments"


@dataclass
class Document:
    file: str
    tables: Dict[str, Columns]
    #: the settings the document gives, in order (their defaults are the core's)
    given: List[Given]
    #: how rows are counted in messages ("row" in a spreadsheet, "record" in JSON)
    row_label: str = "row"
    settings_row_label: str = "row"
    schema: Optional[DocumentSchema] = None
    #: what was read but looks suspicious, located
    warnings: List[Problem] = field(default_factory=list)

    def problem(self, table: str, index: Optional[int], column: Optional[str], message: str) -> Problem:
        """A problem of the table's row `index` (from 0; None: the table)
        located in this document's file, table, row and column."""
        row = int(self.tables[table].rows[index]) if index is not None else None
        return Problem(message, file=self.file, table=table, row=row, column=column, row_label=self.row_label)

    def rows_only(self) -> Document:
        """This document without its cells: what locating a problem needs
        (each row's number in the file), once the core holds the tables."""
        tables = {name: Columns(name, t.rows, {}, {}) for name, t in self.tables.items()}
        return dataclasses.replace(self, tables=tables)

    def settings(self, overrides: Optional[Dict[str, Any]] = None) -> List[Tuple[str, Any]]:
        """The (key, value) pairs for the core: the document's settings, then
        the `overrides` (keyword arguments; None: not given)."""
        pairs = [(g.key, g.value) for g in self.given]
        return pairs + [(k, v) for k, v in (overrides or {}).items() if v is not None]

    def locate(self, p: Problem, overrides: Optional[Dict[str, Any]] = None) -> Problem:
        """A core problem (table, row index) placed in the file: the table's
        row as the file numbers it, the setting's row, or the argument."""
        if p.table == "settings" and p.index is not None:
            if p.index < len(self.given):
                g = self.given[p.index]
                return Problem(p.message, file=self.file, table="settings", row=g.row, column=p.column,
                               row_label=self.settings_row_label)
            keys = [k for k, v in (overrides or {}).items() if v is not None]
            key = keys[p.index - len(self.given)] if p.index - len(self.given) < len(keys) else None
            return Problem(p.message, table=ARGUMENTS, column=key)
        if p.table == "settings":
            return Problem(p.message, file=self.file, table="settings", column=p.column)
        table = self.tables.get(p.table)
        if table is not None and p.index is not None and p.index < len(table):
            return self.problem(p.table, p.index, p.column, p.message)
        return Problem(p.message, file=self.file, table=p.table, column=p.column)

    def relocate(self, e: InputError, what: str, overrides: Optional[Dict[str, Any]] = None) -> InputError:
        """`e`, raised by the core, with its problems placed in the file."""
        if not e.problems:
            # Its fields as they are, the file named.
            named = copy.copy(e)
            named.args = (f"{self.file}: {e}",)
            return named
        return e.relocated(lambda p: self.locate(p, overrides),
                           f"{self.file}: {len(e.problems)} problem(s) in the {what}")

    def resolved(self, kind: str, overrides: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
        """Every setting of a `kind` document, checked by the core, with its
        defaults: the document's settings, then `overrides`."""
        try:
            return _core.check_settings(kind, self.settings(overrides))
        except InputError as e:
            raise self.relocate(e, f"{kind} document's settings", overrides) from None

    def table(self, name: str):
        """A table as the core takes it (`_core.Table`): the columns the
        document has, numbers as float arrays (NaN: empty), text and flags
        as lists (None: empty)."""
        t = self.tables[name]
        return _core.Table(name, dict(t.values), {c: unit_of(c) for c in t.values})


_NUMBER = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$")
_AMBIGUOUS = re.compile(r"^[+-]?\d{1,3},\d{3}$")


def parse_number(value: Any, decimal: str = "auto") -> Optional[float]:
    """A number from a cell: numbers as they are; text as a user types it,
    with spaces or apostrophes separating thousands, and the decimal mark
    `decimal` says (the setting decimal_separator): "point" (commas then
    separate thousands), "comma" (points then do), or "auto": a point, or a
    comma unless it is followed by exactly three digits (4,040: 4.040 or
    4040?), which is refused. Returns None for an empty cell; raises
    ValueError otherwise."""
    if value is None:
        return None
    if isinstance(value, (bool, list, dict)):
        raise ValueError(_kind_of(value))
    if isinstance(value, (int, float)):
        try:
            v = float(value)
        except OverflowError:
            raise ValueError(f"{value} (too large)") from None
    else:
        text = str(value).strip().replace("\u00a0", "").replace(" ", "").replace("'", "")
        if text == "":
            return None
        if text.lower().lstrip("+-") in ("nan", "inf", "infinity"):
            raise ValueError(f"'{value}' (not finite)")
        if decimal == "point":
            text = text.replace(",", "")
        elif decimal == "comma":
            text = text.replace(".", "").replace(",", ".")
        elif "," in text:
            if "." in text or text.count(",") > 1:
                raise ValueError(f"'{value}' (a point and a comma, or two commas: say which is the decimal mark "
                                 "with the setting decimal_separator, point or comma)")
            if _AMBIGUOUS.match(text):
                raise ValueError(f"'{value}' is ambiguous (a decimal comma, or a thousands separator?): say "
                                 "which with the setting decimal_separator, point or comma")
            text = text.replace(",", ".")
        if not _NUMBER.match(text):
            raise ValueError(f"'{value}'")
        v = float(text)
    if not math.isfinite(v):
        raise ValueError(f"'{value}' (not finite)")
    return v


def _parse_bool(value: Any) -> Optional[bool]:
    if value is None or (isinstance(value, str) and value.strip() == ""):
        return None
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)) and value in (0, 1):  # a spreadsheet's 1 and 0
        return bool(value)
    text = str(value).strip().lower()
    if text in ("true", "yes", "1", "y"):
        return True
    if text in ("false", "no", "0", "n"):
        return False
    raise ValueError(f"'{value}'")


def choice_list(choices: Sequence[str]) -> str:
    """"a, b or c"."""
    if len(choices) < 2:
        return "".join(choices)
    return ", ".join(choices[:-1]) + " or " + choices[-1]


def _kind_of(value: Any) -> str:
    """What a value that is no cell's value is, in words."""
    return "true or false" if isinstance(value, bool) else "a list" if isinstance(value, list) else "an object"


def convert(value: Any, kind: str, choices: Sequence[str] = (), range: Optional[Range] = None,
            decimal: str = "auto") -> Any:
    """Convert one raw cell; raises ValueError with what was wrong."""
    if kind == "text":
        if value is None:
            return None
        if isinstance(value, (bool, list, dict)):
            raise ValueError(_kind_of(value))
        # A spreadsheet stores the id 7 as the number 7.0.
        text = str(int(value)) if isinstance(value, float) and value.is_integer() else str(value).strip()
        return text or None
    if kind == "bool":
        return _parse_bool(value)
    if kind == "choice":
        if value is None or str(value).strip() == "":
            return None
        text = str(value).strip().lower()
        if text not in choices:
            raise ValueError(f"'{value}'")
        return text
    v = parse_number(value, decimal)
    if v is None:
        return None
    if kind == "int":
        if not float(v).is_integer():
            raise ValueError(f"'{value}' is not a whole number")
        v = int(v)
    why = range.refuses(v) if range is not None else None
    if why:
        raise ValueError(f"{value} {why}")
    return v


def _expectation(col: Column) -> str:
    words = col.range.words()
    return {
        "number": "a number",
        "int": "a whole number",
        "bool": "true or false",
        "choice": choice_list(col.choices),
        "text": "text",
    }[col.kind] + (f" {words}" if words and col.kind in ("number", "int") else "")


#: More problems than this in one column of a table are summarised.
SUMMARISED = 5


def _summarised(problems: List[Problem]) -> List[Problem]:
    """Every problem, but a column with more than SUMMARISED problems of one
    kind as one line: how many, and the first rows."""
    groups: Dict[tuple, List[Problem]] = {}
    for p in problems:
        kind = p.message.split(",")[0].split(" got ")[0]
        groups.setdefault((p.table, p.column, kind), []).append(p)
    out = []
    for (table, column, _), group in groups.items():
        if len(group) <= SUMMARISED or column is None:
            out += group
            continue
        first = group[0]
        rows = ", ".join(str(p.row) for p in group[:SUMMARISED])
        out.append(Problem(f"{len(group)} cells: {first.message} (and so on; {first.row_label}s {rows}, ...)",
                           file=first.file, table=table, column=column, row=None, row_label=first.row_label))
    return out


def _header_below(raw: RawTable, table: Table) -> Optional[int]:
    """The spreadsheet row below row 1 that holds the table's required
    column names, if one does (a title row above the header)."""
    required = {c.name for c in table.columns if c.required}
    for k, row in enumerate(raw.preview):
        names = {str(v).strip().lower() for v in row if v not in (None, "")}
        if required and required <= names:
            return k + 2
    return None


def _numbers(cells: Any, col: Column, decimal: str) -> Tuple[np.ndarray, List[Tuple[int, str]]]:
    """A number column's cells as floats (NaN: empty) and the problems of its
    cells (index, what was given); a column the reader gave as numbers is
    checked as a whole."""
    bad: List[Tuple[int, str]] = []
    if isinstance(cells, np.ndarray):
        a = cells
    else:
        a = np.full(len(cells), math.nan)
        for i, v in enumerate(cells):
            if v is None:
                continue
            if type(v) is float and math.isfinite(v):
                a[i] = v
                continue
            try:
                x = parse_number(v, decimal)
            except ValueError as e:
                bad.append((i, str(e)))
                continue
            if x is not None:
                a[i] = x
    given = ~np.isnan(a)
    if col.kind == "int":
        for i in np.flatnonzero(given & (a != np.floor(a))):
            bad.append((int(i), f"'{a[i]:g}' is not a whole number"))
    for i in np.flatnonzero(given & col.range.outside(a)):
        bad.append((int(i), f"{a[i]:g}"))
    return a, sorted(bad)


def _cells(cells: Any, col: Column, decimal: str, clean: bool) -> Tuple[Any, List[Tuple[int, str]]]:
    """A column's cells converted to its kind, and the problems of its
    cells (index, what was given); `clean`: the cells are all None or text
    with no space around it."""
    if col.kind in ("number", "int"):
        return _numbers(cells, col, decimal)
    if col.kind == "text" and clean and not isinstance(cells, np.ndarray):
        return cells, []
    if isinstance(cells, np.ndarray):  # read as numbers (an empty column, say)
        cells = [None if math.isnan(x) else float(x) for x in cells]
    if col.kind == "text" and all(type(v) is str for v in cells):
        return [v.strip() or None for v in cells], []
    out: List[Any] = []
    bad: List[Tuple[int, str]] = []
    for i, v in enumerate(cells):
        try:
            out.append(convert(v, col.kind, col.choices, None, decimal))
        except ValueError as e:
            out.append(None)
            bad.append((i, str(e)))
    return out, bad


def _validate_table(doc: RawDocument, raw: RawTable, table: Table, decimal: str,
                    problems: List[Problem], required: bool) -> Columns:
    label = raw.row_label
    mine: List[Problem] = []
    rows = np.asarray(raw.rows, dtype=np.int64)

    def problem(message: str, row: Optional[int] = None, column: Optional[str] = None) -> None:
        mine.append(Problem(message, file=doc.file, table=raw.name, row=row, column=column, row_label=label))

    empty = Columns(table.name, np.zeros(0, dtype=np.int64), {}, {})
    if not len(rows):
        if required:
            problem("the table has no rows")
        problems += mine
        return empty
    missing = [c.name for c in table.columns if c.required and c.name not in raw.columns]
    if missing and (below := _header_below(raw, table)):
        problem(f"the column names must be in row 1; they are in row {below} (delete the rows above it)")
        problems += mine
        return empty
    for name in missing:
        problem(f"missing required column '{name}'")
    values: Dict[str, Any] = {}
    for col in table.columns:
        if col.name not in raw.columns:
            continue
        v, bad = _cells(raw.columns[col.name], col, decimal, col.name in raw.clean)
        for i, given in bad:
            problem(f"expected {_expectation(col)}, got {given}", int(rows[i]), col.name)
        if col.required:
            if isinstance(v, np.ndarray):
                blank = np.flatnonzero(np.isnan(v))
            else:
                blank = [i for i, x in enumerate(v) if x is None] if None in v else []
            failed = {i for i, _ in bad}
            for i in blank:
                if int(i) not in failed:
                    problem(f"empty; expected {_expectation(col)}", int(rows[i]), col.name)
        values[col.name] = v
    keys = values.get(table.key, []) if table.key else []
    if len(set(keys) - {None}) < len(keys) - keys.count(None):  # a key repeats: say where
        seen: Dict[str, int] = {}
        for i, key in enumerate(keys):
            if key is None:
                continue
            if key in seen:
                problem(f"duplicate {table.key} '{key}' (first at {label} {seen[key]})", int(rows[i]), table.key)
            else:
                seen[key] = int(rows[i])
    problems += _summarised(mine)
    return Columns(table.name, rows, values, {c: table.column(c).kind for c in values})


def _decimal(doc: RawDocument, problems: List[Problem]) -> str:
    """The document's decimal_separator (its raw setting, read first: the
    tables' cells depend on it)."""
    for key, (row, value) in doc.settings.items():
        if key.strip().lower() == "decimal_separator":
            text = str(value).strip().lower() if value is not None else "auto"
            if text in ("auto", "point", "comma"):
                return text
            problems.append(Problem(f"setting 'decimal_separator': expected auto, point or comma, got '{value}'",
                                    file=doc.file, table="settings", row=row, column="value",
                                    row_label=doc.settings_row_label))
    return "auto"


def _validate_settings(doc: RawDocument, settings: Sequence[Setting], decimal: str,
                       problems: List[Problem]) -> List[Given]:
    """Each setting's cell converted to its kind (a key the schema does not
    know is passed on as it is: the core names it and its nearest key)."""
    known = {s.key: s for s in settings}
    out: List[Given] = []
    seen: Dict[str, Optional[int]] = {}
    for key, (row, value) in doc.settings.items():
        where = dict(file=doc.file, table="settings", row=row, row_label=doc.settings_row_label)
        folded = key.strip().lower()
        if folded in seen:
            problems.append(Problem(f"setting '{key}' is given twice", column="key", **where))
            continue
        seen[folded] = row
        s = known.get(folded)
        if s is None:
            # The core refuses the key (naming its nearest); whatever the value
            # is, it goes as a value the core takes.
            out.append(Given(key, value if isinstance(value, (bool, int, float, str)) else repr(value), row))
            continue
        try:
            v = convert(value, s.kind, s.choices, None, decimal)
        except ValueError as e:
            expected = _expectation(Column(key, s.kind, choices=s.choices))
            problems.append(Problem(f"setting '{key}': expected {expected}, got {e}", column="value", **where))
            continue
        if v is not None:
            out.append(Given(s.key, v, row))
    return out


#: Tables a document may carry for people, not read: the template's
#: instructions, the simulator's truth.
NOT_READ = ("instructions", "truth", "truth_stations")

#: Unit words of column names (x_mm), and others a user might write (x_m).
_UNITS = {"m", "mm", "cm", "um", "km", "in", "ft", "deg", "gon", "mgon", "grad", "rad", "mrad", "arcsec",
          "arcmin", "ppm", "s", "px"}


def resembles(name: str, known: Sequence[str]) -> Optional[str]:
    """The known name that `name` (not known) looks like a misspelling of,
    or the same quantity in another unit or without one (x_m or x for x_mm,
    hz_gon for hz_deg); None if it resembles none."""
    stem, _, unit = name.rpartition("_")
    for k in known:
        k_stem, _, k_unit = k.rpartition("_")
        if k_unit in _UNITS and k_stem and (name == k_stem or (stem == k_stem and unit in _UNITS)):
            return k
    near = difflib.get_close_matches(name, known, n=1, cutoff=0.8)
    return near[0] if near else None


def _unread(doc: RawDocument, schema: DocumentSchema, problems: List[Problem], warnings: List[Problem]) -> None:
    """Tables and columns the document has and the schema does not: refused
    when they resemble one it reads (a misspelling, or another unit, read as
    nothing would be a silent wrong answer), else a warning that they are
    ignored."""
    names = [t.name for t in schema.tables]
    for name, raw in doc.tables.items():
        table = schema.table(name) if name in names else None
        if table is None:
            if name in NOT_READ:
                continue
            near = resembles(name, names)
            if near:
                problems.append(Problem(f"table '{raw.name}' is not one of the {schema.kind} document's; did you "
                                        f"mean '{near}'?", file=doc.file, table=raw.name))
            else:
                warnings.append(Problem("the table is not one metronet reads (ignored)", file=doc.file,
                                        table=raw.name))
            continue
        known = [c.name for c in table.columns]
        ignored = []
        for column in raw.header:
            if column in known or not column:
                continue
            near = resembles(column, known)
            if near:
                problems.append(Problem(f"not a column of this table; did you mean '{near}'? (rename it: a note "
                                        "column needs a name unlike the table's columns)", file=doc.file,
                                        table=raw.name, column=column))
            else:
                ignored.append(column)
        if ignored:
            warnings.append(Problem(f"column(s) {', '.join(repr(c) for c in ignored)} not read (ignored)",
                                    file=doc.file, table=raw.name))


def validate(doc: RawDocument, schema: DocumentSchema) -> Document:
    """Convert and check every table of `doc`; raise InputError listing
    every problem, or return the typed document."""
    problems: List[Problem] = []
    warnings = list(doc.warnings)
    decimal = _decimal(doc, problems)
    _unread(doc, schema, problems, warnings)
    tables: Dict[str, Columns] = {}
    given = _validate_settings(doc, schema.settings, decimal, problems)
    for table in schema.tables:
        required = table.required and not any(g.key == k and g.value == v for g in given
                                               for k, v in table.optional_when)
        raw = doc.tables.get(table.name)
        if raw is None:
            if required:
                found = f" (the file has {', '.join(doc.sheets)})" if doc.sheets else ""
                problems.append(Problem(f"missing table '{table.name}'{found}", file=doc.file))
            tables[table.name] = Columns(table.name, np.zeros(0, dtype=np.int64), {}, {})
            continue
        tables[table.name] = _validate_table(doc, raw, table, decimal, problems, required)
    if problems:
        raise InputError(f"{doc.file}: {len(problems)} problem(s) in the {schema.kind} document", problems)
    return Document(doc.file, tables, given, doc.row_label, doc.settings_row_label, schema, warnings)


def table_from_rows(name: str, rows: Sequence[Dict[str, Any]], header: Optional[Sequence[str]] = None,
                    shape: str = "rows"):
    """A core table (`_core.Table`) of row dicts: the columns `header` (by
    default every key, in the order first seen), each column's unit from its
    name."""
    if header is None:
        seen: Dict[str, None] = {}
        for r in rows:
            seen.update(dict.fromkeys(r))
        header = list(seen)
    cols = {h: [r.get(h) for r in rows] for h in header}
    return _core.Table(name, cols, {h: unit_of(h) for h in header}, shape)


def table_from_columns(name: str, columns: Dict[str, Any]):
    """A core table (`_core.Table`) of columns (arrays, (N, k) arrays of
    k numbers a row, or lists), each column's unit from its name."""
    return _core.Table(name, columns, {h: unit_of(h) for h in columns})


def record(name: str, fields: Dict[str, Any]):
    """A core table of one row, written to JSON as an object (a summary)."""
    return table_from_rows(name, [fields], list(fields), shape="record")


def plain(obj: Any) -> Any:
    """Results with the core's tables as plain Python objects: a table of
    rows as a list of dicts, a record as a dict, a list as a list."""
    if isinstance(obj, _core.Table):
        return {"rows": obj.rows, "record": obj.record, "list": obj.values}[obj.shape]()
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    return obj
