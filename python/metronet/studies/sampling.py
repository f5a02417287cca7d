"""The Monte Carlo of a network's point covariances as a study: the chunks
of samples (metronet-core's `network::monte_carlo`: sample k seeded by the
root seed and k, chunks of 20 summed in chunk order) run as tasks wherever
the scheduler says, each worker building the network's sampler once. The
result is bit for bit the adjustment's own `monte_carlo_samples`, whatever
the number of workers."""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from .. import _core
from ..io.schema import NETWORK
from .runner import run


@dataclass(frozen=True)
class Shared:
    """What every task gets once: the network's tables (the core's, which
    pickle as their columns), whether it is planned, the settings, and a
    token naming this study's sampler in each worker's cache."""

    tables: Tuple[Any, ...]
    planned: bool
    settings: Tuple[Tuple[str, Any], ...]
    token: str


#: Per process (a worker, or this one): the samplers of the studies it runs.
_SAMPLERS: Dict[str, Any] = {}


def _sampler(shared: Shared):
    if shared.token not in _SAMPLERS:
        net = _core.Network(list(shared.tables), shared.planned)
        _SAMPLERS.clear()  # one study at a time per worker
        _SAMPLERS[shared.token] = net.sampler(list(shared.settings))
    return _SAMPLERS[shared.token]


def _chunk(shared: Shared, seed: int, first: int, count: int) -> np.ndarray:
    """One task: the sums of d d^T over its samples, (points, 6): xx, yy,
    zz, xy, xz, yz."""
    return _sampler(shared).sums(seed, first, count)


#: Where each of the six entries goes in the 3x3 matrix (both halves).
_ROWS, _COLS = np.array([0, 1, 2, 0, 0, 1]), np.array([0, 1, 2, 1, 2, 2])


@dataclass
class MonteCarloResult:
    """Point covariances by Monte Carlo: a priori (the noise is drawn from
    the weights; compare with sx_mm / sigma0), in mm^2, in the order of
    `point_ids`."""

    point_ids: List[str]
    covariance: np.ndarray
    samples: int
    seed: int

    @property
    def sd(self) -> np.ndarray:
        """(points, 3) standard deviations, mm."""
        return np.sqrt(np.diagonal(self.covariance, axis1=1, axis2=2))


def monte_carlo(network, samples: int, *, seed: int = 0, scheduler: Optional[str] = None,
                progress: bool = True, **settings: Any) -> MonteCarloResult:
    """The Monte Carlo point covariances of `network` (a metronet.Network)
    adjusted with its settings and `settings` (keyword arguments as for
    Network.adjust): `samples` samples from root `seed`, spread as the
    `scheduler` says (runner.py)."""
    most = NETWORK.setting("monte_carlo_samples").range.high
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or not 1 <= samples <= most:
        raise ValueError(f"samples: expected a whole number from 1 to {most:g}, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**63:
        raise ValueError(f"seed: expected a whole number from 0 to 2^63 - 1, got {seed!r}")
    pairs = network.settings_for("monte_carlo", settings)
    shared = Shared(tuple(network.tables), network.planned, tuple(pairs), uuid.uuid4().hex)
    # Built here first: its problems located in the document before any
    # task, and the sampler of an in-process run.
    _SAMPLERS.clear()
    _SAMPLERS[shared.token] = network.sampler(pairs, settings)
    chunks = _core.monte_carlo_chunks(int(samples))
    sums: List[Optional[np.ndarray]] = [None] * len(chunks)
    for i, s in run(_chunk, shared, [(int(seed), first, count) for first, count in chunks], scheduler=scheduler,
                    label=f"Monte Carlo, {samples} samples", progress=progress):
        sums[i] = s
    total = np.zeros((len(network.point_ids), 6))
    for s in sums:  # in chunk order, as the core adds them
        total += s
    covariance = np.empty((len(total), 3, 3))
    covariance[:, _ROWS, _COLS] = total / samples
    covariance[:, _COLS, _ROWS] = total / samples
    return MonteCarloResult(network.point_ids, covariance, int(samples), int(seed))
