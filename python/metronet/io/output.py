"""Writing result files safely: never over the input, never over an existing
file unless asked, and atomically (a failed run leaves nothing behind)."""

from __future__ import annotations

import glob
import os
from pathlib import Path
from typing import Callable, List, Sequence, Tuple

from ..errors import InputError


def default_output(input_path: Path, suffix: str = None) -> Path:
    """`IN-results.EXT` beside the input."""
    suffix = suffix or input_path.suffix
    return input_path.with_name(f"{input_path.stem}-results{suffix}")


def check_target(out: Path, inputs: Sequence[Path], force: bool) -> None:
    """Refuse an output before any work: the input itself, an existing file
    (without `force`), a folder, a folder that does not exist or that this
    user cannot write."""
    for i in inputs:
        if out.exists() and i.exists() and os.path.samefile(out, i) or out.resolve() == i.resolve():
            raise InputError(f"{out}: refusing to write the results over the input file")
    if out.is_dir():
        raise InputError(f"{out}: a folder; name the file")
    if out.exists() and not force:
        raise InputError(f"{out}: the file exists; use --force to overwrite it")
    if not out.parent.exists():
        raise InputError(f"{out}: the folder {out.parent} does not exist")
    if not os.access(out.parent, os.W_OK | os.X_OK):
        raise InputError(f"{out}: the folder {out.parent} cannot be written")


#: What a temporary file's name says: `.NAME.PID.metronet-partial.SUFFIX`.
PARTIAL = "metronet-partial"


def _partial(out: Path) -> Path:
    return out.with_name(f".{out.name}.{os.getpid()}.{PARTIAL}{out.suffix}")


def _remove_stale(out: Path) -> None:
    """Remove what a run killed while writing `out` left behind: temporary
    files of processes that no longer exist."""
    for stale in out.parent.glob(f".{glob.escape(out.name)}.*.{PARTIAL}*"):
        pid = stale.name[len(out.name) + 2:].split(".", 1)[0]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            stale.unlink(missing_ok=True)
        except PermissionError:
            pass


def write_atomic(out: Path, write: Callable[[Path], None], replace: bool = False) -> None:
    """Call `write(tmp)` on a temporary file beside `out`, then give it the
    final name (see `write_together`)."""
    write_together([(out, write)], replace)


def _publish(tmp: Path, out: Path, replace: bool) -> None:
    """Give `tmp` the name `out`: replacing a file there only with
    `replace`; otherwise the name is taken exclusively (a hard link), so a
    run that wrote it meanwhile is not overwritten."""
    if replace:
        os.replace(tmp, out)
        return
    try:
        os.link(tmp, out)
    except FileExistsError:
        raise InputError(f"{out}: the file appeared while metronet was writing it (another run?); nothing was "
                         "written; use --force to overwrite it") from None
    except OSError:
        # A file system without hard links: claim the name, then fill it.
        try:
            os.close(os.open(out, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            raise InputError(f"{out}: the file appeared while metronet was writing it (another run?); nothing "
                             "was written; use --force to overwrite it") from None
        os.replace(tmp, out)
        return
    tmp.unlink(missing_ok=True)


def write_together(outputs: Sequence[Tuple[Path, Callable[[Path], None]]], replace: bool = False) -> None:
    """Write several files as one: each to a temporary file beside it
    (named `.NAME.PID.metronet-partial.SUFFIX`, so that a later run removes
    what a killed one left), then all given their names; if any write
    fails, none of them is left behind. An existing file is replaced only
    with `replace` (--force)."""
    temps: List[Path] = []
    published: List[Path] = []
    try:
        for out, write in outputs:
            _remove_stale(out)
            tmp = _partial(out)
            tmp.unlink(missing_ok=True)
            temps.append(tmp)
            write(tmp)
        # A results file gets the user's usual permissions.
        mask = os.umask(0)
        os.umask(mask)
        for tmp in temps:
            os.chmod(tmp, 0o666 & ~mask)
        for (out, _), tmp in zip(outputs, temps):
            _publish(tmp, out, replace)
            published.append(out)
    except BaseException:
        # A later file refused: the ones already named go too.
        if not replace:
            for out in published:
                out.unlink(missing_ok=True)
        raise
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)
