"""Reading documents and writing results, whatever the file kind: `.json`
or `.xlsx`, chosen by the file's suffix."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Dict, Optional, Sequence

from .. import _core
from ..errors import InputError
from . import excel, jsonfile
from .output import check_target, write_atomic
from .schema import DOCUMENTS
from .tables import Document, RawDocument, record, table_from_rows, validate

#: What results are written as, and what documents are read from.
SUFFIXES = (".json", ".xlsx")
INPUT_SUFFIXES = (".json", ".xlsx", ".ods")


def check_suffix(path: Path, allowed=SUFFIXES) -> str:
    """The file kind by the suffix of `path`, lower-case; refused when not
    `allowed`."""
    suffix = path.suffix.lower()
    if path.is_dir():
        raise InputError(f"{path}: a folder; name the file")
    if suffix not in allowed:
        raise InputError(f"{path}: unknown file kind '{path.suffix}'; expected {' or '.join(allowed)}")
    return suffix


def read(path: Path) -> RawDocument:
    """A document's tables and settings as the file has them (`load`
    validates them)."""
    path = Path(path)
    suffix = check_suffix(path, INPUT_SUFFIXES)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    return jsonfile.read(path) if suffix == ".json" else excel.read(path)


def load(path: Path, kind: str) -> Document:
    """Read and validate a document of `kind` ("transform", ...)."""
    return validate(read(path), DOCUMENTS[kind])


def save(out: Path, results: Dict[str, Any], sheets: Callable[[Dict[str, Any]], Sequence],
         inputs: Sequence[Path], force: bool = False,
         charts: Optional[Callable[[Dict[str, Any]], Sequence]] = None) -> None:
    """Write results as JSON or as a workbook (with `charts(results)` if given),
    atomically, never over an input, with their provenance."""
    out = Path(out)
    check_target(out, [Path(p) for p in inputs], force)
    write_atomic(out, results_writer(out, with_provenance(results, inputs), sheets, charts), force)


def with_provenance(results: Dict[str, Any], inputs: Sequence[Path]) -> Dict[str, Any]:
    """The results with where they come from first (`provenance`: the
    metronet version, the input file(s) as named, the time they were
    written, UTC, to the second); a results workbook's Summary opens with
    them."""
    from datetime import datetime, timezone

    from .. import __version__

    provenance = {"metronet": __version__, "input": ", ".join(str(p) for p in inputs),
                  "written_utc": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    return {"provenance": provenance, **results}


def results_writer(out: Path, results: Dict[str, Any], sheets: Callable[[Dict[str, Any]], Sequence],
                   charts: Optional[Callable[[Dict[str, Any]], Sequence]] = None) -> Callable[[Path], None]:
    """What writes the results to a file of `out`'s kind (JSON or workbook)."""
    if check_suffix(Path(out)) == ".json":
        return lambda tmp: _core.write_json_file(str(tmp), results)
    return lambda tmp: excel.write(tmp, sheets(results), charts(results) if charts else None, flag=_critical_w(results))


def _critical_w(results: Dict[str, Any]) -> float:
    """The |w| beyond which a workbook highlights a normalised residual: the
    results' critical value of the w-test (a network's summary states it),
    3 where they state none."""
    summary = results.get("summary")
    if isinstance(summary, _core.Table):
        summary = summary.record()
    value = (summary or {}).get("critical_w")
    return float(value) if value is not None else 3.0


def save_document(out: Path, doc: Dict[str, Any], force: bool = False) -> None:
    """Write an input document (its tables, as core tables or lists of row
    objects, and `settings`) as JSON or as a workbook with one sheet per
    table."""
    out = Path(out)
    suffix = check_suffix(out)
    check_target(out, [], force)
    if suffix == ".json":
        text = jsonfile.dumps(doc)
        write_atomic(out, lambda tmp: tmp.write_text(text, encoding="utf-8"), force)
        return
    sheets = []
    for name, rows in doc.items():
        if name == "settings":
            sheets.append(("settings", record("settings", rows)))
        else:
            sheets.append((name, rows if isinstance(rows, _core.Table) else table_from_rows(name, rows)))
    write_atomic(out, lambda tmp: excel.write(tmp, sheets), force)
