"""[LiQuLi2020]'s rocket-sled field test simulated by the core
(`rust/core/src/network/simulate.rs`): a network document with the truth in
an extra table `truth`, and blunders added to it for the studies."""

from __future__ import annotations

import copy
from typing import Any, Dict, List, Tuple

from .. import _core
from ..io.tables import plain


def rocket_sled_tables(markers: int = 1000, spacing_m: float = 3.0, seed: int = 1, noise: float = 1.0,
                       repeats: int = 10, temporary_offset_m: float = 60.0,
                       tracker_range_m: float = 80.0) -> Dict[str, Any]:
    """The simulated survey as a network document of the core's tables (what
    the writers take as they are), with its settings, its `truth` (points)
    and `truth_stations` (poses: position and rotation, X = R x + t)."""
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
    return doc


def rocket_sled(markers: int = 1000, spacing_m: float = 3.0, seed: int = 1, noise: float = 1.0,
                repeats: int = 10, temporary_offset_m: float = 60.0, tracker_range_m: float = 80.0) -> Dict[str, Any]:
    """The simulated survey as a network document of plain tables (lists of
    row objects, as a JSON file holds them), with the truth in `truth` and
    `truth_stations`."""
    return plain(rocket_sled_tables(markers, spacing_m, seed, noise, repeats, temporary_offset_m, tracker_range_m))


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
