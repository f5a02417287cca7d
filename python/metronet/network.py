"""Network adjustment of combined laser-tracker and total-station networks
([LiQuLi2020]): a network document checked by the core, its adjustment or
pre-analysis, and the results as the core's tables.

    net = metronet.load_network("survey.json")
    result = net.adjust(datum="free")
    result.summary["sigma0"], result.points_table(), result.to_dict()

Units at this level are the files': millimetres, degrees, arc seconds.
Conventions: rust/core/src/conventions.rs.
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from . import _core
from .errors import InputError, Problem
from .io.schema import NETWORK
from .io.tables import Document, plain


def _keywords(call: str, given: Dict[str, Any]) -> None:
    """Refuse keyword arguments that are no network setting (TypeError)."""
    known = [s.key for s in NETWORK.settings]
    for key in given:
        if key not in known:
            near = difflib.get_close_matches(key, known, n=1)
            hint = f"; did you mean '{near[0]}'?" if near else ""
            raise TypeError(f"{call}() got an unexpected keyword argument '{key}'{hint}")


class Network:
    """A network document checked by the core, its ids resolved."""

    def __init__(self, doc: Document, planned: bool = False):
        """`planned`: a network not yet measured (`plan`): an observation
        row without readings plans every component its instrument reads
        (hz, v, sd; x, y, z for a generic instrument), one with some plans
        those (their values are ignored)."""
        self.planned = planned
        #: The document's tables as the core took them (shared with it, not copied).
        self.tables = [doc.table(t.name) for t in NETWORK.tables]
        try:
            self._core = _core.Network(self.tables, planned)
        except InputError as e:
            raise doc.relocate(e, "network document") from None
        #: The document as far as locating problems needs it (the core holds its tables).
        self.doc = doc.rows_only()
        #: What was read but looks suspicious, located in the file.
        self.warnings: List[Problem] = list(doc.warnings) + [
            doc.locate(Problem(message, table=table, index=row, column=column))
            for table, row, column, message in self._core.warnings]

    @property
    def point_ids(self) -> List[str]:
        return self._core.point_ids

    @property
    def station_ids(self) -> List[str]:
        return self._core.station_ids

    def settings_for(self, call: str, overrides: Dict[str, Any]) -> List[Tuple[str, Any]]:
        """The (key, value) settings of a run: the document's, then the
        keyword arguments of `call` (TypeError for one that is no setting)."""
        _keywords(call, overrides)
        return self.doc.settings(overrides)

    def _core_call(self, run, pairs: List[Tuple[str, Any]], overrides: Dict[str, Any]):
        try:
            return run(pairs)
        except InputError as e:
            raise self.doc.relocate(e, "network document's settings", overrides) from None

    def _run(self, call: str, overrides: Dict[str, Any]) -> NetworkResult:
        run = self._core.plan if call == "plan" else self._core.adjust
        return NetworkResult(self, self._core_call(run, self.settings_for(call, overrides), overrides))

    def sampler(self, pairs: List[Tuple[str, Any]], overrides: Optional[Dict[str, Any]] = None):
        """The core's Monte Carlo sampler of the least-squares adjustment
        with these settings (metronet.studies)."""
        return self._core_call(self._core.sampler, list(pairs), overrides or {})

    def adjust(self, *, datum: Optional[str] = None, weighting: Optional[str] = None,
               earth_model: Optional[str] = None, snooping: Optional[bool] = None, robust: Optional[str] = None,
               **settings: Any) -> NetworkResult:
        """Adjust the network; keyword arguments (any setting of the network
        document, None: not given) override the settings table."""
        return self._run("adjust", {"datum": datum, "weighting": weighting, "earth_model": earth_model,
                                    "snooping": snooping, "robust": robust, **settings})

    def plan(self, *, datum: Optional[str] = None, earth_model: Optional[str] = None,
             **settings: Any) -> NetworkResult:
        """Pre-analysis: the expected precision of the planned network from
        its layout (the points' coordinates, the stations' planned x_mm,
        y_mm, z_mm and heading_deg) before anything is measured; covariances
        a priori (sigma0 = 1)."""
        if not self.planned:
            raise ValueError("plan() needs a network loaded with planned=True (load_network(path, planned=True))")
        return self._run("plan", {"datum": datum, "earth_model": earth_model, **settings})


def load_network(path, planned: bool = False) -> Network:
    """Read and check a network document (.json or .xlsx); `planned`: a
    network to pre-analyse (`Network.plan`)."""
    from .io.files import load

    return Network(load(Path(path), "network"), planned=planned)


class NetworkResult:
    """An adjusted network: the core's result tables (`tables`: summary,
    points, stations, observations, scale_bars, and as the run asks
    rejected, downweighted, unchecked, solver), the solver's `report`, and
    the points with their covariances as arrays."""

    def __init__(self, network: Network, core):
        self.network = network
        self._core = core
        self._tables: Dict[str, Any] = {}
        #: The summary's fields (sigma0, dof, the global test, the settings used).
        self.summary: Dict[str, Any] = core.table("summary").record()
        #: The solver's report: termination, iterations, usable, message, brief, cost_history.
        self.report: Dict[str, Any] = core.report

    @property
    def tables(self) -> Dict[str, Any]:
        """The result tables by name (`_core.Table`), made when first read."""
        if not self._tables:
            self._tables = {name: self._core.table(name) for name in self._core.table_names()}
        return self._tables

    @property
    def points(self) -> np.ndarray:
        """Adjusted points (N, 3), mm, in the order of the points table."""
        return self._core.points

    def _computed(self, covariance: Optional[np.ndarray], what: str) -> np.ndarray:
        if covariance is None:
            raise ValueError(f"{what}: the network was adjusted with covariance = none (coordinates only); "
                             "set covariance to a_posteriori or a_priori for it")
        return covariance

    @property
    def point_covariance(self) -> np.ndarray:
        """Every point's covariance (N, 3, 3), mm^2 (ValueError with covariance = none)."""
        return self._computed(self._core.point_covariance, "point_covariance")

    @property
    def monte_carlo_covariance(self) -> Optional[np.ndarray]:
        """The points' Monte Carlo covariances (N, 3, 3), mm^2, a priori, if
        the run had a Monte Carlo (`monte_carlo_samples`, or
        `with_monte_carlo`)."""
        return self._core.monte_carlo_covariance

    def with_monte_carlo(self, mc) -> NetworkResult:
        """This result with the point covariances of a Monte Carlo study
        (metronet.studies.monte_carlo): the points table then carries
        mc_sx_mm, mc_sy_mm, mc_sz_mm as with `monte_carlo_samples`."""
        if list(mc.point_ids) != self.network.point_ids:
            raise ValueError("the Monte Carlo study is of another network (its points differ)")
        return NetworkResult(self.network, self._core.with_monte_carlo(mc.covariance))

    @property
    def station_position_covariance(self) -> np.ndarray:
        """Every station position's covariance (S, 3, 3), mm^2 (ValueError with covariance = none)."""
        return self._computed(self._core.station_position_covariance, "station_position_covariance")

    def points_table(self) -> List[Dict[str, Any]]:
        return self.tables["points"].rows()

    def stations_table(self) -> List[Dict[str, Any]]:
        return self.tables["stations"].rows()

    def observations_table(self) -> List[Dict[str, Any]]:
        """One row per observation: residual (measured minus adjusted), w and
        redundancy per component, and `w` the largest in magnitude."""
        return self.tables["observations"].rows()

    def scale_bars_table(self) -> List[Dict[str, Any]]:
        return self.tables["scale_bars"].rows()

    def rejected_table(self) -> List[Dict[str, Any]]:
        """Observations rejected by data snooping, in the order rejected."""
        t = self.tables.get("rejected")
        return t.rows() if t is not None else []

    def results(self) -> Dict[str, Any]:
        """The results object the writers take: the core's tables, and the
        warnings (located messages)."""
        out: Dict[str, Any] = dict(self.tables)
        out["warnings"] = [str(w) for w in self.network.warnings]
        return out

    def to_dict(self) -> Dict[str, Any]:
        """The results as plain Python objects (docs/datamodel.md)."""
        return plain(self.results())
