"""Validation of documents read from any file kind against their schema.

A reader (`jsonio`, `excel`) yields `RawTable`s: for each table, the header
and the rows as cell values with the row number a user sees (the spreadsheet
row, or the record number in a JSON list). `validate` converts every cell,
reports every problem with file, table, row and column in one pass, and
raises `InputError` if there is any."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence

from .errors import InputError, Problem
from .schema import Column, DocumentSchema, Setting, Table


@dataclass
class RawTable:
    name: str
    header: List[str]
    #: (row number as the user sees it, {column: raw value})
    rows: List[tuple]
    #: how rows are counted in messages: "row" (spreadsheet) or "record" (JSON)
    row_label: str = "row"


@dataclass
class RawDocument:
    file: str
    tables: Dict[str, RawTable]
    #: key -> (row number, raw value)
    settings: Dict[str, tuple] = field(default_factory=dict)
    #: how the settings' rows are counted in messages
    settings_row_label: str = "row"
    #: how the tables' rows are counted in messages ("row" or "record")
    row_label: str = "row"


@dataclass
class Record:
    row: int
    values: Dict[str, Any]


@dataclass
class Document:
    file: str
    tables: Dict[str, List[Record]]
    settings: Dict[str, Any]
    #: columns present in each table
    columns: Dict[str, List[str]]
    #: how rows are counted in messages ("row" in a spreadsheet, "record" in JSON)
    row_label: str = "row"

    def problem(self, table: str, record: Optional[Record], column: Optional[str], message: str) -> Problem:
        """A problem located in this document's file, table, row and column."""
        return Problem(message, file=self.file, table=table, row=record.row if record else None, column=column,
                       row_label=self.row_label)


_NUMBER = re.compile(r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?$")


def parse_number(value: Any) -> Optional[float]:
    """A number from a cell: numbers as they are; text as a user types it,
    with a decimal comma and spaces or apostrophes as thousands separators.
    Returns None for an empty cell; raises ValueError otherwise."""
    if value is None:
        return None
    if isinstance(value, bool):
        raise ValueError("a boolean")
    if isinstance(value, (int, float)):
        v = float(value)
    else:
        text = str(value).strip().replace("\u00a0", "").replace(" ", "").replace("'", "")
        if text == "":
            return None
        if text.lower().lstrip("+-") in ("nan", "inf", "infinity"):
            raise ValueError(f"'{value}' (not finite)")
        if not _NUMBER.match(text):
            raise ValueError(f"'{value}'")
        v = float(text.replace(",", "."))
    if not math.isfinite(v):
        raise ValueError(f"'{value}' (not finite)")
    return v


def _parse_bool(value: Any) -> Optional[bool]:
    if value is None or (isinstance(value, str) and value.strip() == ""):
        return None
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in ("true", "yes", "1", "y"):
        return True
    if text in ("false", "no", "0", "n"):
        return False
    raise ValueError(f"'{value}'")


def convert(value: Any, kind: str, choices: Sequence[str] = (), positive: bool = False,
            nonnegative: bool = False) -> Any:
    """Convert one raw cell; raises ValueError with what was wrong."""
    if kind == "text":
        if value is None:
            return None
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
            raise ValueError(f"'{value}' is not one of {', '.join(choices)}")
        return text
    v = parse_number(value)
    if v is None:
        return None
    if kind == "int":
        if not float(v).is_integer():
            raise ValueError(f"'{value}' is not a whole number")
        v = int(v)
    if positive and v <= 0:
        raise ValueError(f"{value} must be greater than 0")
    if nonnegative and v < 0:
        raise ValueError(f"{value} must not be negative")
    return v


def _expectation(col: Column) -> str:
    return {
        "number": "a number",
        "int": "a whole number",
        "bool": "true or false",
        "choice": "one of " + ", ".join(col.choices),
        "text": "text",
    }[col.kind] + (" greater than 0" if col.positive else "") + (" of at least 0" if col.nonnegative else "")


def _validate_table(doc: RawDocument, table: Table, problems: List[Problem]) -> tuple:
    raw = doc.tables[table.name]
    label = raw.row_label

    def problem(message: str, row: Optional[int] = None, column: Optional[str] = None) -> None:
        problems.append(Problem(message, file=doc.file, table=table.name, row=row, column=column,
                                row_label=label))

    if not raw.rows:
        if table.required:
            problem("the table has no rows")
        return [], []
    missing = [c.name for c in table.columns if c.required and c.name not in raw.header]
    for name in missing:
        problem(f"missing required column '{name}'")
    known = {c.name: c for c in table.columns}
    records = []
    seen: Dict[str, int] = {}
    for row, values in raw.rows:
        out = {}
        for name, col in known.items():
            if name not in raw.header:
                continue
            try:
                v = convert(values.get(name), col.kind, col.choices, col.positive, col.nonnegative)
            except ValueError as e:
                problem(f"expected {_expectation(col)}, got {e}", row, name)
                continue
            if v is None and col.required:
                problem(f"empty; expected {_expectation(col)}", row, name)
            out[name] = v
        if table.key and out.get(table.key) is not None:
            key = out[table.key]
            if key in seen:
                problem(f"duplicate {table.key} '{key}' (first at {label} {seen[key]})", row, table.key)
            else:
                seen[key] = row
        records.append(Record(row, out))
    return records, [c for c in raw.header if c in known]


def _validate_settings(doc: RawDocument, settings: Sequence[Setting], problems: List[Problem]) -> Dict[str, Any]:
    out = {s.key: s.default for s in settings}
    known = {s.key: s for s in settings}
    for key, (row, value) in doc.settings.items():
        s = known.get(key)
        if s is None:
            # Unknown keys are kept and ignored, as unknown columns are.
            continue
        try:
            v = convert(value, s.kind, s.choices)
        except ValueError as e:
            expected = _expectation(Column(key, s.kind, choices=s.choices))
            problems.append(Problem(f"setting '{key}': expected {expected}, got {e}",
                                    file=doc.file, table="settings", row=row, column="value",
                                    row_label=doc.settings_row_label))
            continue
        if v is not None:
            out[key] = v
    return out


def validate(doc: RawDocument, schema: DocumentSchema) -> Document:
    """Convert and check every table of `doc`; raise InputError listing
    every problem, or return the typed document."""
    problems: List[Problem] = []
    tables, columns = {}, {}
    for table in schema.tables:
        if table.name not in doc.tables:
            if table.required:
                problems.append(Problem(f"missing table '{table.name}'", file=doc.file))
            tables[table.name], columns[table.name] = [], []
            continue
        tables[table.name], columns[table.name] = _validate_table(doc, table, problems)
    settings = _validate_settings(doc, schema.settings, problems)
    if problems:
        raise InputError(f"{doc.file}: {len(problems)} problem(s) in the {schema.kind} document", problems)
    return Document(doc.file, tables, settings, columns, doc.row_label)
