"""JSON documents: one object, one key per table holding a list of row
objects, and `settings` as an object (DATAMODEL.md). Records are numbered
from 1 in messages."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, Problem
from .tables import RawDocument, RawTable


def read(path: Path) -> RawDocument:
    """A JSON document's tables and settings, read by the core's reader into
    columns (numbers stay arrays of numbers); keys read case-insensitively,
    a key given twice in one object refused, every problem located."""
    from .. import _core

    data = Path(path).read_bytes()
    if data.startswith(b"\xef\xbb\xbf"):  # a byte-order mark, as some Windows editors write
        data = data[3:]
    doc = _core.read_json(data)
    if "unreadable" in doc:
        line, column, message = doc["unreadable"]
        raise InputError(f"{path}: not valid JSON", [Problem(f"{message} (column {column})", file=str(path),
                                                             row=line, row_label="line")])
    problems = [Problem(message, file=str(path), table=table, row=record, column=key, row_label="record")
                for table, record, key, message in doc["problems"]]
    if problems:
        raise InputError(f"{path}: {len(problems)} problem(s)", problems)
    tables = {}
    for name, records, columns in doc["tables"]:
        cells = {c.lower(): v for c, v, _ in columns}
        clean = {c.lower() for c, _, is_clean in columns if is_clean}
        tables[name.lower()] = RawTable(name, cells, np.arange(1, records + 1), row_label="record", clean=clean)
    settings = {k: (k, v) for k, v in doc["settings"] or []}
    return RawDocument(str(path), tables, settings, settings_row_label="key", row_label="record",
                       sheets=[t[0] for t in doc["tables"]])


def dumps(results: Any) -> str:
    """JSON text of a results object: dicts, lists, numbers, text, numpy
    arrays and the core's tables (a list of row objects, one a line); NaN
    and infinities as null."""
    from .. import _core

    return _core.write_json(results)
