"""JSON documents: one object, one key per table holding a list of row
objects, and `settings` as an object (DATAMODEL.md). Records are numbered
from 1 in messages."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .errors import InputError, Problem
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
                settings = {k: (None, v) for k, v in value.items()}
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
    """JSON text of a results object (NaN is written as null)."""
    return json.dumps(_clean(results), indent=1, allow_nan=False) + "\n"


def _clean(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, float) and v != v:
        return None
    if hasattr(v, "tolist"):
        return _clean(v.tolist())
    return v
