"""JSON documents: one object, one key per table holding a list of row
objects, and `settings` as an object (DATAMODEL.md). Records are numbered
from 1 in messages."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..errors import InputError, Problem
from .tables import RawDocument, RawTable


def read(path: Path) -> RawDocument:
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except UnicodeDecodeError as e:
        raise InputError(f"{path}: not a UTF-8 text file ({e.reason})") from None
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not valid JSON", [Problem(e.msg, file=str(path), row=e.lineno,
                                                             row_label="line")]) from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object with one key per table")
    problems, tables = [], {}
    settings = {}
    for name, value in data.items():
        if name == "settings":
            if not isinstance(value, dict):
                problems.append(Problem("expected an object of key: value", file=str(path), table=name))
            else:
                settings = {k: (k, v) for k, v in value.items()}
            continue
        if not isinstance(value, list):
            problems.append(Problem("expected a list of row objects", file=str(path), table=name))
            continue
        header: list = []
        rows = []
        for i, rec in enumerate(value, start=1):
            if not isinstance(rec, dict):
                problems.append(Problem("expected an object", file=str(path), table=name, row=i,
                                        row_label="record"))
                continue
            for k in rec:
                if k not in header:
                    header.append(k)
            rows.append((i, rec))
        tables[name] = RawTable(name, header, rows, row_label="record")
    if problems:
        raise InputError(f"{path}: {len(problems)} problem(s)", problems)
    return RawDocument(str(path), tables, settings, settings_row_label="key", row_label="record")


def dumps(results: Any) -> str:
    """JSON text of a results object: dicts, lists, numbers, text, numpy
    arrays and the core's tables (a list of row objects, one a line); NaN
    and infinities as null."""
    from .. import _core

    return _core.write_json(results)
