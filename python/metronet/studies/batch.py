"""A batch of documents as a study: each input adjusted, fitted or posed by
its kind (network, transformation, laser target) exactly as its own
command would, its results written into one folder. A failing input is
reported with its located problems and the batch goes on."""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence

from ..errors import InputError, MetronetError
from .runner import run

#: The command of each kind of document.
COMMAND = {"network": "adjust", "transform": "transform", "pose": "pose"}


@dataclass
class Outcome:
    """One input's run: its kind (None if unknown), exit status (the
    command's: 0 done, 2 bad input, 3 undetermined), results file (None if
    none was written), and what the command printed."""

    input: str
    kind: Optional[str]
    status: int
    output: Optional[str]
    console: str
    errors: str


def kind_of(path: Path) -> str:
    """The kind of document a file holds, by its tables: `observations`
    (network), `source` and `target` (transform), `readings` (pose)."""
    from ..io import excel, files, jsonfile

    suffix = files.check_suffix(path, files.INPUT_SUFFIXES)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    names = set((jsonfile.read(path) if suffix == ".json" else excel.read(path)).tables)
    kinds = [k for k, needed in (("network", {"observations"}), ("transform", {"source", "target"}),
                                 ("pose", {"readings"})) if needed <= names]
    if len(kinds) != 1:
        found = ", ".join(sorted(names)) or "none"
        raise InputError(f"{path}: not one network (observations), transformation (source, target) or "
                         f"laser-target (readings) document; its tables: {found}")
    return kinds[0]


def results_path(path: Path, outdir: Path, suffix: str) -> Path:
    return outdir / f"{path.stem}-results{suffix}"


def _one(options: tuple, path: str) -> Outcome:
    """One task: the input's command, its output captured."""
    from .. import cli

    outdir, suffix, force = options
    source = Path(path)
    out, err = io.StringIO(), io.StringIO()
    kind = None
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            kind = kind_of(source)
        except MetronetError as e:
            print(f"metronet: error: {e}", file=err)
            status = e.exit_code
        else:
            target = results_path(source, Path(outdir), suffix)
            status = cli.main([COMMAND[kind], path, "-o", str(target)] + (["--force"] if force else []))
    written = results_path(source, Path(outdir), suffix)
    return Outcome(path, kind, status, str(written) if status == 0 else None, out.getvalue(), err.getvalue())


def batch(paths: Sequence, outdir, *, format: str = "json", force: bool = False, scheduler: Optional[str] = None,
          progress: bool = True) -> List[Outcome]:
    """Run every input by its kind, results into `outdir` (made if needed)
    as STEM-results.json (or .xlsx), in the order given. Two inputs of one
    stem, or `outdir` a file, are refused before any work; a folder made
    for a batch of which nothing was done is removed."""
    if format not in ("json", "xlsx"):
        raise InputError(f"format '{format}': expected json or xlsx")
    outdir, sources = Path(outdir), [Path(p) for p in paths]
    if outdir.exists() and not outdir.is_dir():
        raise InputError(f"{outdir}: a file; name a folder for the results")
    seen = {}
    for p in sources:
        if p.stem in seen:
            raise InputError(f"{p} and {seen[p.stem]} would both write {results_path(p, outdir, '.' + format)}; "
                             "rename one")
        seen[p.stem] = p
    made = not outdir.exists()
    outdir.mkdir(parents=True, exist_ok=True)
    options = (str(outdir), "." + format, force)
    outcomes: List[Optional[Outcome]] = [None] * len(sources)
    try:
        for i, outcome in run(_one, options, [(str(p),) for p in sources], scheduler=scheduler,
                              label=f"batch, {len(sources)} documents", progress=progress):
            outcomes[i] = outcome
    finally:
        if made and not any(outdir.iterdir()):  # nothing done: nothing left behind
            outdir.rmdir()
    return outcomes
