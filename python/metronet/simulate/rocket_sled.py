"""[LiQuLi2020]'s rocket-sled field test simulated by the core
(`rust/core/src/network/simulate.rs`): a network document with the truth in
an extra table `truth`, and blunders added to it for the studies."""

from __future__ import annotations

import copy
import math
from typing import Any, Dict, List, Tuple

import numpy as np

from .. import _core
from ..errors import InputError
from ..io.tables import plain


def rocket_sled_tables(markers: int = 1000, spacing_m: float = 3.0, seed: int = 1, noise: float = 1.0,
                       repeats: int = 10, temporary_offset_m: float = 60.0, tracker_range_m: float = 80.0,
                       control_every_m: float = 0.0, control_sigma_mm: float = 1.0) -> Dict[str, Any]:
    """The simulated survey as a network document of the core's tables (what
    the writers take as they are), with its settings, its `truth` (points)
    and `truth_stations` (poses: position and rotation, X = R x + t).

    `control_every_m` > 0: control along the track, as a long one has it
    (GNSS or a geodetic traverse): the first marker, one every so many
    metres and the last are control points, their coordinates the truth
    plus noise of `control_sigma_mm` in each axis (seeded by `seed`), and
    the datum is the control; else the track datum (first to last
    marker)."""
    problems = [f"{name}: {value}: must be a finite number of at least 0"
                for name, value in (("control_every_m", control_every_m), ("control_sigma_mm", control_sigma_mm))
                if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)
                                                   and value >= 0)]
    if problems:
        raise InputError("simulation: " + "; ".join(problems))
    tables, truth, truth_stations = _core.simulate_rocket_sled(markers, spacing_m, seed, noise, repeats,
                                               temporary_offset_m=temporary_offset_m,
                                               tracker_range_m=tracker_range_m)
    doc: Dict[str, Any] = {t.name: t for t in tables}
    points = doc["points"]
    ids = [i for i, role in zip(points.column("id"), points.column("role")) if role == "marker"]
    doc["settings"] = {"datum": "track", "first_point": ids[0], "last_point": ids[-1], "weighting": "instrument",
                       "earth_model": "sphere"}
    doc["truth"] = truth
    doc["truth_stations"] = truth_stations
    if control_every_m > 0:
        _control_along(doc, max(1, round(control_every_m / spacing_m)), control_sigma_mm, seed)
    return doc


def _control_along(doc: Dict[str, Any], every: int, sigma_mm: float, seed: int) -> None:
    """Every `every`-th marker (and the last) made a control point known to
    `sigma_mm`, and the control datum."""
    points, truth = doc["points"], doc["truth"]
    ids, roles = list(points.column("id")), np.array(points.column("role"), dtype=object)
    assert list(truth.column("id")) == ids  # (the simulation's truth is its points', in order)
    markers = np.flatnonzero(roles == "marker")
    chosen = np.union1d(markers[::every], markers[-1:])
    roles[chosen] = "control"
    rng = np.random.default_rng(seed)
    columns: Dict[str, Any] = {"id": ids, "role": roles.tolist()}
    for axis in ("x_mm", "y_mm", "z_mm"):
        known = np.full(len(ids), np.nan)
        known[chosen] = np.asarray(truth.column(axis))[chosen] + rng.normal(0.0, sigma_mm, len(chosen))
        columns[axis] = [None if math.isnan(v) else v for v in known.tolist()]
    sigma = np.full(len(ids), np.nan)
    sigma[chosen] = sigma_mm
    columns["sigma_mm"] = [None if math.isnan(v) else v for v in sigma.tolist()]
    doc["points"] = _core.Table("points", columns, {c: "mm" for c in ("x_mm", "y_mm", "z_mm", "sigma_mm")})
    doc["settings"] = {"datum": "control", "weighting": "instrument", "earth_model": "sphere"}


def rocket_sled(markers: int = 1000, spacing_m: float = 3.0, seed: int = 1, noise: float = 1.0,
                repeats: int = 10, temporary_offset_m: float = 60.0, tracker_range_m: float = 80.0,
                control_every_m: float = 0.0, control_sigma_mm: float = 1.0) -> Dict[str, Any]:
    """The simulated survey as a network document of plain tables (lists of
    row objects, as a JSON file holds them), with the truth in `truth` and
    `truth_stations`."""
    return plain(rocket_sled_tables(markers, spacing_m, seed, noise, repeats, temporary_offset_m, tracker_range_m,
                                    control_every_m, control_sigma_mm))


def inject_blunders(doc: Dict[str, Any], observations: List[Dict[str, Any]], sizes,
                    min_redundancy: float = 0.3) -> Tuple[Dict[str, Any], List[Tuple[str, str, str]]]:
    """A copy of a simulated network document with blunders of `sizes`
    sigma (each the stated sigma of its instrument) added to observation
    components that something checks (redundancy >= `min_redundancy` in
    `observations`, a results table of the clean document), spread evenly
    over the survey. Returns the document and the (station, point,
    component) of each blunder."""
    candidates = [(i, c) for i, r in enumerate(observations) for c in ("sd", "hz", "v")
                  if (r.get(f"r_{c}") or 0) >= min_redundancy]
    picks = [candidates[k * len(candidates) // len(sizes)] for k in range(len(sizes))]
    instruments = {i["id"]: i for i in doc["instruments"]}
    stations = {s["id"]: s["instrument"] for s in doc["stations"]}
    bad = copy.deepcopy(doc)
    for (i, comp), size in zip(picks, sizes):
        o = bad["observations"][i]
        inst = instruments[stations[o["station"]]]
        k = inst.get("coverage_k", 2)
        if comp == "sd":
            o["sd_mm"] += size * (inst["distance_a_mm"] + inst["distance_b_ppm"] * 1e-6 * o["sd_mm"]) / k
        else:
            angle = inst.get("angle_v_arcsec", inst["angle_arcsec"]) if comp == "v" else inst["angle_arcsec"]
            o[f"{comp}_deg"] += size * angle / k / 3600
    return bad, [(observations[i]["station"], observations[i]["point"], c) for i, c in picks]
