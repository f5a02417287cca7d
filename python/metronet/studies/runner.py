"""Where a study's tasks run: in this process, on a dask.distributed
LocalCluster, or on any dask scheduler. Every task gets the study's shared
data once (scattered to the workers), its own arguments, and gives back a
compact result; the runner yields (task index, result) as tasks finish,
with a progress bar. Which worker runs a task, and in what order they
finish, changes nothing: the studies combine results by task index.

Schedulers: None or "none" (in this process, one task after another),
"local" (a LocalCluster, one single-threaded worker process per core),
"local:K" (K workers), or a scheduler's address ("tcp://host:8786", what
dask-jobqueue or a Kubernetes cluster gives).
"""

from __future__ import annotations

import logging
import os
import sys
from contextlib import ExitStack
from typing import Any, Callable, Iterator, Optional, Sequence, Tuple

from ..errors import InputError

_said_serial = False


def _distributed():
    """dask.distributed, or None (said once) when the extra is missing."""
    global _said_serial
    try:
        import distributed
    except ImportError:
        if not _said_serial:
            print("metronet: dask.distributed is not installed (pip install metronet[distributed]); "
                  "running in this process", file=sys.stderr)
            _said_serial = True
        return None
    return distributed


def check_scheduler(scheduler: Optional[str]) -> Optional[str]:
    """The scheduler as given, or InputError naming what is allowed."""
    if scheduler in (None, "none", "local") or str(scheduler).startswith(("tcp://", "tls://", "inproc://")):
        return scheduler
    if str(scheduler).startswith("local:"):
        k = str(scheduler)[len("local:"):]
        if k.isdigit() and int(k) >= 1:
            return scheduler
    raise InputError(f"scheduler '{scheduler}': expected none, local, local:K (K workers, K >= 1) or a "
                     "scheduler's address (tcp://host:port)")


def run(task: Callable, shared: Any, args: Sequence[Tuple], *, scheduler: Optional[str] = None,
        label: str = "tasks", progress: bool = True) -> Iterator[Tuple[int, Any]]:
    """Run task(shared, *args[i]) for every i where `scheduler` says; yield
    (i, result) as each finishes. A task's exception is raised here."""
    check_scheduler(scheduler)
    dist = None if scheduler in (None, "none") else _distributed()
    with ExitStack() as stack:
        bar = stack.enter_context(_Progress(label, len(args), progress))
        if dist is None:
            for i, a in enumerate(args):
                result = task(shared, *a)
                bar.advance()
                yield i, result
            return
        client = _client(dist, scheduler, stack)
        data = client.scatter(shared, broadcast=True, hash=False)
        # One message submits them all; results come back as they finish.
        batch = client.map(task, [data] * len(args), *zip(*args), pure=False) if args else []
        index = {f.key: i for i, f in enumerate(batch)}
        for f, result in dist.as_completed(batch, with_results=True, loop=client.loop):
            bar.advance()
            yield index[f.key], result


#: The environment of the worker processes a LocalCluster starts: dask's
#: MALLOC_TRIM_THRESHOLD_ unset (setting it fixes glibc's mmap threshold, so
#: every large block the solver frees goes back to the system and faults in
#: again: 4x the page faults, 13-17 % slower), one malloc arena (a worker
#: runs its task on a thread, whose own arena faults as much again).
WORKER_ENVIRONMENT = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                      "distributed.nanny.pre-spawn-environ.MALLOC_ARENA_MAX": 1}


def _client(dist, scheduler: str, stack: ExitStack):
    """A dask client (closed with `stack`): of a new LocalCluster, or of
    the scheduler at an address."""
    if scheduler.startswith("local"):
        import dask

        workers = int(scheduler.split(":")[1]) if ":" in scheduler else (os.cpu_count() or 1)
        with dask.config.set(WORKER_ENVIRONMENT):
            cluster = stack.enter_context(dist.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                silence_logs=logging.ERROR))
        return stack.enter_context(dist.Client(cluster, set_as_default=False))
    return stack.enter_context(dist.Client(scheduler, set_as_default=False))


class _Progress:
    """A progress bar on stderr (rich), or nothing."""

    def __init__(self, label: str, total: int, shown: bool):
        self.label, self.total, self.shown = label, total, shown

    def __enter__(self):
        if self.shown:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn, TimeRemainingColumn

            self.progress = Progress("[progress.description]{task.description}", BarColumn(),
                                     MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
                                     console=Console(stderr=True))
            self.progress.__enter__()
            self.task = self.progress.add_task(self.label, total=self.total)
        return self

    def advance(self) -> None:
        if self.shown:
            self.progress.advance(self.task)

    def __exit__(self, *exc) -> None:
        if self.shown:
            self.progress.__exit__(*exc)
