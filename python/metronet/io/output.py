"""Writing result files safely: never over the input, never over an existing
file unless asked, and atomically (a failed run leaves nothing behind)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable, Sequence, Tuple

from ..errors import InputError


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
    write_together([(out, write)])


def write_together(outputs: Sequence[Tuple[Path, Callable[[Path], None]]]) -> None:
    """Write several files as one: each to a temporary file beside it, then
    all renamed; if any write fails, none of them is left behind."""
    temps = []
    try:
        for out, write in outputs:
            fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=out.suffix, dir=out.parent)
            os.close(fd)
            temps.append(Path(tmp))
            write(Path(tmp))
        # mkstemp makes the file private; a results file gets the user's usual permissions.
        mask = os.umask(0)
        os.umask(mask)
        for (out, _), tmp in zip(outputs, temps):
            os.chmod(tmp, 0o666 & ~mask)
            os.replace(tmp, out)
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)
