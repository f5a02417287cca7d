"""Reading documents and writing results, whatever the file kind: `.json`
or `.xlsx`, chosen by the file's suffix."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Dict, Sequence

from . import excel, jsonio
from .errors import InputError
from .output import check_target, write_atomic
from .schema import DOCUMENTS
from .tables import Document, validate

SUFFIXES = (".json", ".xlsx")


def _kind(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(f"{path}: unknown file kind '{path.suffix}'; expected .json or .xlsx")
    return suffix


def load(path: Path, kind: str) -> Document:
    """Read and validate a document of `kind` ("transform", ...)."""
    path = Path(path)
    suffix = _kind(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    raw = jsonio.read(path) if suffix == ".json" else excel.read(path)
    return validate(raw, DOCUMENTS[kind])


def save(out: Path, results: Dict[str, Any], sheets: Callable[[Dict[str, Any]], Sequence],
         inputs: Sequence[Path], force: bool = False) -> None:
    """Write results as JSON or as a workbook, atomically, never over an input."""
    out = Path(out)
    suffix = _kind(out)
    check_target(out, [Path(p) for p in inputs], force)
    if suffix == ".json":
        text = jsonio.dumps(results)
        write_atomic(out, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    else:
        write_atomic(out, lambda tmp: excel.write(tmp, sheets(results)))
