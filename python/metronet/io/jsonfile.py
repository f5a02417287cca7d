"""JSON documents: one object, one key per table holding a list of row
objects, and `settings` as an object (DATAMODEL.md). Records are numbered
from 1 in messages."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, List

from ..errors import InputError, Problem
from .tables import RawDocument, RawTable


class _Duplicate(str):
    """A key an object gives twice (folded to lower case)."""


def _pairs(pairs):
    """An object from its pairs, a key given twice (case ignored) kept as a
    `_Duplicate` entry so that the reader can refuse it, located."""
    out: dict = {}
    for k, v in pairs:
        folded = k.strip().lower() if isinstance(k, str) else k
        if folded in out:
            out[_Duplicate(folded + "\0" + str(len(out)))] = k
            continue
        out[folded] = v
    return out


def _duplicates(obj: dict) -> List[str]:
    return [obj[k] for k in obj if isinstance(k, _Duplicate)]


def read(path: Path) -> RawDocument:
    """A JSON document's tables and settings; keys read case-insensitively,
    a key given twice in one object refused."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"), object_pairs_hook=_pairs)
    except UnicodeDecodeError as e:
        raise InputError(f"{path}: not a UTF-8 text file ({e.reason})") from None
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not valid JSON", [Problem(e.msg, file=str(path), row=e.lineno,
                                                             row_label="line")]) from None
    except RecursionError:
        raise InputError(f"{path}: the JSON is nested too deeply to be a metronet document") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object with one key per table")
    problems, tables = [], {}
    settings = {}
    for key in _duplicates(data):
        problems.append(Problem(f"the document gives '{key}' twice", file=str(path)))
    for name, value in data.items():
        if isinstance(name, _Duplicate):
            continue
        if name == "settings":
            if not isinstance(value, dict):
                problems.append(Problem("expected an object of key: value", file=str(path), table=name))
            else:
                for key in _duplicates(value):
                    problems.append(Problem(f"setting '{key}' is given twice", file=str(path), table=name))
                settings = {k: (k, v) for k, v in value.items() if not isinstance(k, _Duplicate)}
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
            for key in _duplicates(rec):
                problems.append(Problem(f"the record gives '{key}' twice", file=str(path), table=name, row=i,
                                        row_label="record"))
            rec = {k: v for k, v in rec.items() if not isinstance(k, _Duplicate)}
            for k in rec:
                if k not in header:
                    header.append(k)
            rows.append((i, rec))
        tables[name] = RawTable(name, header, rows, row_label="record")
    if problems:
        raise InputError(f"{path}: {len(problems)} problem(s)", problems)
    return RawDocument(str(path), tables, settings, settings_row_label="key", row_label="record",
                       sheets=[k for k in data if not isinstance(k, _Duplicate)])


def dumps(results: Any) -> str:
    """JSON text of a results object: dicts, lists, numbers, text, numpy
    arrays and the core's tables (a list of row objects, one a line); NaN
    and infinities as null."""
    from .. import _core

    return _core.write_json(results)
