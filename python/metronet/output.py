"""Writing result files safely: never over the input, never over an existing
file unless asked, and atomically (a failed run leaves nothing behind)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable, Sequence

from .errors import InputError


def default_output(input_path: Path, suffix: str = None) -> Path:
    """`IN-results.EXT` beside the input."""
    suffix = suffix or input_path.suffix
    return input_path.with_name(f"{input_path.stem}-results{suffix}")


def check_target(out: Path, inputs: Sequence[Path], force: bool) -> None:
    for i in inputs:
        if out.exists() and i.exists() and os.path.samefile(out, i) or out.resolve() == i.resolve():
            raise InputError(f"{out}: refusing to write the results over the input file")
    if out.exists() and not force:
        raise InputError(f"{out}: the file exists; use --force to overwrite it")
    if not out.parent.exists():
        raise InputError(f"{out}: the folder {out.parent} does not exist")


def write_atomic(out: Path, write: Callable[[Path], None]) -> None:
    """Call `write(tmp)` on a temporary file beside `out`, then rename it."""
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=out.suffix, dir=out.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
