"""Network adjustment of combined laser-tracker and total-station networks
([LiQuLi2020]): the network document (DATAMODEL.md) resolved to the core's
input, the adjustment, and its results in the DATAMODEL's shape.

    net = metronet.load_network("survey.json")
    result = net.adjust(datum="free")
    result.summary["sigma0"], result.points_table(), result.to_dict()

Units at this level are the files': millimetres, degrees, arc seconds.
Conventions: rust/core/src/conventions.rs.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any, Dict, List, Optional

import numpy as np

from . import _core
from .errors import InputError, Problem
from .tables import Document, Record

ARCSEC = math.pi / (180 * 3600)
DEG = math.pi / 180
NAN = float("nan")


def _num(v: Optional[float]) -> float:
    return NAN if v is None else float(v)


class Network:
    """A validated network document with its ids resolved."""

    def __init__(self, doc: Document, planned: bool = False):
        """`planned`: a network not yet measured (`plan`): an observation
        row without readings plans every component its instrument reads
        (hz, v, sd; x, y, z for a generic instrument), one with some plans
        those (their values are ignored)."""
        self.doc = doc
        self.planned = planned
        self._problems: List[Problem] = []
        self.payload = self._payload()
        if self._problems:
            raise InputError(f"{doc.file}: {len(self._problems)} problem(s) in the network document", self._problems)

    def _problem(self, table: str, rec: Optional[Record], column: Optional[str], message: str) -> None:
        self._problems.append(self.doc.problem(table, rec, column, message))

    def _index(self, table: str) -> Dict[str, int]:
        return {r.values["id"]: i for i, r in enumerate(self.doc.tables[table])}

    def _ref(self, index: Dict[str, int], table: str, rec: Record, column: str, target: str) -> int:
        key = rec.values.get(column)
        if key not in index:
            self._problem(table, rec, column, f"'{key}' is not an id of table '{target}'")
            return 0
        return index[key]

    def _payload(self) -> Dict[str, Any]:
        t = self.doc.tables
        instruments, stations, points = t["instruments"], t["stations"], t["points"]
        inst_index, station_index, point_index = self._index("instruments"), self._index("stations"), \
            self._index("points")
        kinds, sigma, clockwise = [], [], []
        for rec in instruments:
            v = rec.values
            k = v.get("coverage_k") or 2.0
            kinds.append(v["kind"])
            clockwise.append(v.get("hz_direction") == "cw")
            sigma.append([(v.get("distance_a_mm") or 0.0) / k, (v.get("distance_b_ppm") or 0.0) / k,
                          (v.get("angle_arcsec") or 0.0) * ARCSEC / k, (v.get("point_a_mm") or 0.0) / k,
                          (v.get("point_b_ppm") or 0.0) / k])
        station_instrument = [self._ref(inst_index, "stations", r, "instrument", "instruments") for r in stations]
        roles = [r.values["role"] for r in points]
        approx = np.array([[_num(r.values.get(c)) for c in ("x_mm", "y_mm", "z_mm")] for r in points], float)
        control = np.array([_num(r.values.get("sigma_mm")) if r.values["role"] == "control" else NAN for r in points])
        obs = t["observations"]
        m = len(obs)
        obs_station = np.zeros(m, np.int64)
        obs_point = np.zeros(m, np.int64)
        cartesian = np.zeros(m, np.int64)
        values = np.full((m, 3), NAN)
        sdev = np.full((m, 3), NAN)
        n = np.ones(m, np.int64)
        spherical_cols, cartesian_cols = ("hz_deg", "v_deg", "sd_mm"), ("x_mm", "y_mm", "z_mm")
        for i, rec in enumerate(obs):
            v = rec.values
            obs_station[i] = self._ref(station_index, "observations", rec, "station", "stations")
            obs_point[i] = self._ref(point_index, "observations", rec, "point", "points")
            n[i] = v.get("n") or 1
            sph = [v.get(c) for c in spherical_cols]
            car = [v.get(c) for c in cartesian_cols]
            if any(x is not None for x in car):
                if any(x is not None for x in sph):
                    self._problem("observations", rec, None, "give a spherical reading (hz_deg, v_deg, sd_mm) or a "
                                  "Cartesian one (x_mm, y_mm, z_mm), not both")
                elif any(x is None for x in car):
                    missing = [c for c, x in zip(cartesian_cols, car) if x is None]
                    self._problem("observations", rec, missing[0], "a Cartesian reading needs x_mm, y_mm and z_mm")
                cartesian[i] = 1
                values[i] = [_num(x) for x in car]
                sdev[i] = [_num(v.get(c)) for c in ("s_x_mm", "s_y_mm", "s_z_mm")]
            elif all(x is None for x in sph) and self.planned:
                # Placeholders: the plan computes the readings from the layout.
                if kinds[station_instrument[obs_station[i]]] == "generic":
                    cartesian[i] = 1
                values[i] = [0.0, 0.0, 0.0]
            elif all(x is None for x in sph):
                self._problem("observations", rec, None, "no reading: give hz_deg, v_deg, sd_mm (any of them) or "
                              "x_mm, y_mm, z_mm")
            else:
                hz, vz, sd = sph
                cw = clockwise[station_instrument[obs_station[i]]] if stations else False
                values[i] = [NAN if hz is None else (-hz if cw else hz) * DEG, NAN if vz is None else vz * DEG,
                             _num(sd)]
                sdev[i] = [_num(v.get("s_hz_arcsec")) * ARCSEC, _num(v.get("s_v_arcsec")) * ARCSEC,
                           _num(v.get("s_sd_mm"))]
        bars = t["scale_bars"]
        bar_a = [self._ref(point_index, "scale_bars", r, "point_a", "points") for r in bars]
        bar_b = [self._ref(point_index, "scale_bars", r, "point_b", "points") for r in bars]
        for r, a, b in zip(bars, bar_a, bar_b):
            if a == b and r.values.get("point_a") in point_index:
                self._problem("scale_bars", r, "point_b", "a scale bar needs two different points")
        self.point_ids = [r.values["id"] for r in points]
        self.station_ids = [r.values["id"] for r in stations]
        return {
            "instrument_kind": kinds, "instrument_sigma": np.array(sigma, float).reshape(-1, 5),
            "station_instrument": station_instrument,
            "station_levelled": [bool(r.values.get("levelled")) for r in stations],
            "station_free_scale": [bool(r.values.get("free_scale")) for r in stations],
            "point_role": roles, "point_approx": approx.reshape(-1, 3), "point_control_sigma": control,
            "obs_station": obs_station, "obs_point": obs_point, "obs_cartesian": cartesian, "obs_values": values,
            "obs_sdev": sdev, "obs_n": n,
            "bar_a": bar_a, "bar_b": bar_b, "bar_length": [r.values["length_mm"] for r in bars],
            "bar_sigma": [r.values["sigma_mm"] for r in bars],
            "bar_constraint": [r.values.get("use") == "constraint" for r in bars],
            "station_names": self.station_ids, "point_names": self.point_ids,
        }

    def _options(self, overrides: Dict[str, Any]) -> Dict[str, Any]:
        s = {**self.doc.settings, **{k: v for k, v in overrides.items() if v is not None}}
        index = {p: i for i, p in enumerate(self.point_ids)}
        markers = [i for i, r in enumerate(self.payload["point_role"]) if r == "marker"]
        first, last = 0, 0
        if s["datum"] == "track":
            problems = []
            for key, default in (("first_point", markers[0] if markers else None),
                                 ("last_point", markers[-1] if markers else None)):
                name = s.get(key)
                if name is None and default is None:
                    problems.append(Problem(f"the track datum needs {key} or markers in the points table",
                                            file=self.doc.file, table="settings", column=key))
                elif name is not None and name not in index:
                    problems.append(Problem(f"'{name}' is not an id of table 'points'", file=self.doc.file,
                                            table="settings", column=key))
            if problems:
                raise InputError(f"{self.doc.file}: the track datum is not defined", problems)
            first = index[s["first_point"]] if s.get("first_point") else markers[0]
            last = index[s["last_point"]] if s.get("last_point") else markers[-1]
        return core_options(s, first, last)

    def adjust(self, *, datum: Optional[str] = None, weighting: Optional[str] = None,
               earth_model: Optional[str] = None, snooping: Optional[bool] = None, robust: Optional[str] = None,
               **settings: Any) -> NetworkResult:
        """Adjust the network; keyword arguments override the settings table."""
        options = self._options({"datum": datum, "weighting": weighting, "earth_model": earth_model,
                                 "snooping": snooping, "robust": robust, **settings})
        if options["snooping"] and options["robust"] != "none":
            raise InputError(f"{self.doc.file}: data snooping and robust estimation ({options['robust']}) are two "
                             "ways to handle blunders; choose one (settings snooping, robust or --snooping, --robust)")
        try:
            core = _core.adjust_network(self.payload, options)
        except InputError as e:
            raise self._locate(e) from None
        return NetworkResult(self, core, options)

    def plan(self, *, datum: Optional[str] = None, earth_model: Optional[str] = None,
             **settings: Any) -> NetworkResult:
        """Pre-analysis: the expected precision of the planned network from
        its layout (the points' coordinates, the stations' planned x_mm,
        y_mm, z_mm and heading_deg) before anything is measured; covariances
        a priori (sigma0 = 1)."""
        if not self.planned:
            raise ValueError("plan() needs a network loaded with planned=True (load_network(path, planned=True))")
        problems = []
        for table, message in (("points", "a planned point needs its coordinates"),
                               ("stations", "a planned station needs its position (x_mm, y_mm, z_mm)")):
            for rec in self.doc.tables[table]:
                missing = [c for c in ("x_mm", "y_mm", "z_mm") if rec.values.get(c) is None]
                if missing:
                    problems.append(self.doc.problem(table, rec, missing[0], message))
        setups = [[_num(rec.values.get(c)) for c in ("x_mm", "y_mm", "z_mm")]
                  + [(rec.values.get("heading_deg") or 0.0) * DEG] for rec in self.doc.tables["stations"]]
        if problems:
            raise InputError(f"{self.doc.file}: {len(problems)} problem(s) in the planned network", problems)
        options = self._options({"datum": datum, "earth_model": earth_model, **settings})
        options.update(snooping=False, robust="none", monte_carlo_samples=0, a_priori=True)
        try:
            core = _core.plan_network(self.payload, options, np.array(setups, float).reshape(-1, 4))
        except InputError as e:
            raise self._locate(e) from None
        return NetworkResult(self, core, options)

    def _locate(self, e: InputError) -> InputError:
        """Core problems name observation indices; give them file rows."""
        if not e.problems:
            return InputError(f"{self.doc.file}: {e}")
        obs = self.doc.tables["observations"]
        problems = []
        for p in e.problems:
            if p.table == "observations" and p.index is not None and p.index < len(obs):
                problems.append(self.doc.problem("observations", obs[p.index], None, p.message))
            else:
                problems.append(p)
        return InputError(f"{self.doc.file}: {len(problems)} problem(s) in the network document", problems)


def load_network(path, planned: bool = False) -> Network:
    """Read and validate a network document (.json or .xlsx); `planned`: a
    network to pre-analyse (`Network.plan`)."""
    from .documents import load

    return Network(load(Path(path), "network"), planned=planned)


#: The robust estimators' default k (on the normalised residual): Huber's 2.0
#: leaves good observations nearly alone (4.6 % of them beyond it, slightly
#: down-weighted); the Danish method's 2.5 removes blunders beyond about 4.
ROBUST_K = {"huber": 2.0, "danish": 2.5}


def _unchecked(observations: List[Dict[str, Any]]) -> List[str]:
    """The observation components nothing checks (no MDB): "station -> point component"."""
    return [f"{r['station']} -> {r['point']} {k[4:].split('_')[0]}" for r in observations
            for k, v in r.items() if k.startswith("mdb_") and v is None]


def core_options(settings: Dict[str, Any], first: int = 0, last: int = 0) -> Dict[str, Any]:
    """The core's options from a network document's settings (any left out
    take the schema's defaults); `first`, `last`: the track datum's points."""
    from .schema import NETWORK

    s = {**{x.key: x.default for x in NETWORK.settings}, **settings}
    return {
        "datum": s["datum"], "first": first, "last": last, "weighting": s["weighting"],
        "earth_model": s["earth_model"], "earth_radius_mm": float(s["earth_radius_m"]) * 1000.0,
        "refraction_k": float(s["refraction_k"]), "max_iterations": int(s["max_iterations"]),
        "tolerance": float(s["tolerance"]), "confidence": float(s["confidence"]),
        "snooping": bool(s["snooping"]), "significance": float(s["significance"]),
        "max_rejections": int(s["max_rejections"]),
        "monte_carlo_samples": int(s["monte_carlo_samples"]), "monte_carlo_seed": int(s["monte_carlo_seed"]),
        "robust": s["robust"], "a_priori": s["covariance"] == "a_priori",
        "robust_k": float(s["robust_k"] if s.get("robust_k") is not None else ROBUST_K.get(s["robust"], 0.0)),
    }


COMPONENT_UNITS = {"hz": ("arcsec", 1 / ARCSEC), "v": ("arcsec", 1 / ARCSEC), "sd": ("mm", 1.0),
                   "x": ("mm", 1.0), "y": ("mm", 1.0), "z": ("mm", 1.0)}


class NetworkResult:
    """An adjusted network with its ids; `to_dict()` is the results object."""

    def __init__(self, network: Network, core, options: Dict[str, Any]):
        self.network = network
        self._core = core
        self.options = options
        self.summary = dict(core.summary)
        self.summary.update(datum=options["datum"], weighting=options["weighting"],
                            earth_model=options["earth_model"], confidence=options["confidence"])
        self.points = core.points
        self.point_covariance = core.point_covariance

    def points_table(self) -> List[Dict[str, Any]]:
        # Python floats throughout (not numpy's): the workbook writer and JSON take them faster.
        cov = self.point_covariance
        sd = np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2), 0.0)).tolist()
        ell = self._core.point_ellipsoids.tolist()
        axes = self._core.point_ellipsoid_axes.reshape(-1, 9).tolist()
        h = None if self._core.heights is None else self._core.heights.tolist()
        mc = self._core.monte_carlo_covariance
        xyz = self.points.tolist()
        out = []
        for i, pid in enumerate(self.network.point_ids):
            row = {"id": pid, "role": self.network.payload["point_role"][i],
                   "x_mm": xyz[i][0], "y_mm": xyz[i][1], "z_mm": xyz[i][2],
                   "sx_mm": sd[i][0], "sy_mm": sd[i][1], "sz_mm": sd[i][2], "ellipsoid_mm": ell[i],
                   "ellipsoid_axes": axes[i]}
            if h is not None:
                row["h_mm"] = h[i]
            if mc is not None:
                # Monte Carlo standard deviations, a priori (noise drawn from the weights).
                row.update(zip(("mc_sx_mm", "mc_sy_mm", "mc_sz_mm"), np.sqrt(np.diagonal(mc[i])).tolist()))
            out.append(row)
        return out

    def stations_table(self) -> List[Dict[str, Any]]:
        t, r = self._core.station_positions.tolist(), self._core.station_rotations.reshape(-1, 9).tolist()
        s = np.asarray(self._core.station_scales).tolist()
        return [{"id": sid, "x_mm": t[i][0], "y_mm": t[i][1], "z_mm": t[i][2], "rotation": r[i], "scale": s[i]}
                for i, sid in enumerate(self.network.station_ids)]

    def observations_table(self) -> List[Dict[str, Any]]:
        """One row per observation: residual (measured minus adjusted), w and
        redundancy per component, and `w` the largest in magnitude."""
        payload = self.network.payload
        rows: Dict[int, Dict[str, Any]] = {}
        robust = self.options["robust"] != "none"
        for (kind, index, component), (res, _sigma, red, w, mdb, effect, weight) in zip(
                self._core.row_keys, self._core.row_values.tolist()):
            if kind != "reading":
                continue
            row = rows.setdefault(index, {
                "station": self.network.station_ids[payload["obs_station"][index]],
                "point": self.network.point_ids[payload["obs_point"][index]], "w": None, "ext_mm": None})
            unit, factor = COMPONENT_UNITS[component]
            row[f"res_{component}_{unit}"] = res * factor
            row[f"w_{component}"] = None if math.isnan(w) else w
            row[f"r_{component}"] = red
            # Minimal detectable bias, in the component's unit; None: nothing checks it.
            row[f"mdb_{component}_{unit}"] = None if math.isnan(mdb) else mdb * factor
            # External reliability: the largest shift of the observed point that an undetected bias of MDB size
            # in any component of the reading causes. (Baarda's bias-to-noise ratio, delta0 sqrt((1 - r) / r), is
            # a function of r_: not written.)
            if not math.isnan(effect) and (row.get("ext_mm") is None or effect > row["ext_mm"]):
                row["ext_mm"] = effect
            if robust:
                row[f"f_{component}"] = weight
            if not math.isnan(w) and (row["w"] is None or abs(w) > abs(row["w"])):
                row["w"] = w
        return [rows[i] for i in sorted(rows)]

    def _plan_dict(self) -> Dict[str, Any]:
        """A pre-analysis: the precision and reliability the layout gives;
        nothing measured, so no sigma0, global test or residuals."""
        skip = ("sigma0", "chi2", "chi2_lower", "chi2_upper", "global_test_passed", "cost_history", "converged",
                "iterations", "termination")
        summary = {k: v for k, v in self.summary.items() if k not in skip}
        summary.update(pre_analysis=True, covariance="a_priori")
        observations = [{k: v for k, v in r.items() if not k.startswith(("res_", "w"))}
                        for r in self.observations_table()]
        unchecked = _unchecked(observations)
        summary["unchecked_observations"] = len(unchecked)
        bars = [{k: v for k, v in b.items() if k not in ("adjusted_mm", "error_mm")} for b in self.scale_bars_table()]
        return {"summary": summary, "points": self.points_table(), "stations": self.stations_table(),
                "observations": observations, "scale_bars": bars, "unchecked": unchecked}

    def scale_bars_table(self) -> List[Dict[str, Any]]:
        bars = self.network.doc.tables["scale_bars"]
        values = self._core.bars.tolist()
        return [{"id": r.values["id"], "point_a": r.values["point_a"], "point_b": r.values["point_b"],
                 "use": r.values.get("use") or "check", "length_mm": r.values["length_mm"],
                 "adjusted_mm": values[i][0], "error_mm": values[i][1], "sigma_mm": values[i][2]}
                for i, r in enumerate(bars)]

    def rejected_table(self) -> List[Dict[str, Any]]:
        """Observations rejected by data snooping, in the order rejected."""
        payload, out = self.network.payload, []
        for kind, index, component, w, residual, rnd in self._core.rejected:
            row: Dict[str, Any] = {"round": rnd, "w": w, "component": component}
            if kind == "reading":
                unit, factor = COMPONENT_UNITS[component]
                row.update(station=self.network.station_ids[payload["obs_station"][index]],
                           point=self.network.point_ids[payload["obs_point"][index]],
                           **{f"residual_{unit}": residual * factor})
            elif kind == "bar":
                row.update(scale_bar=self.network.doc.tables["scale_bars"][index].values["id"], residual_mm=residual)
            else:
                row.update(point=self.network.point_ids[index], residual_mm=residual)
            row["reason"] = f"|w| = {abs(w):.2f} > {self._core.critical_w:.2f}"
            out.append(row)
        return out

    def to_dict(self) -> Dict[str, Any]:
        if self.network.planned:
            return self._plan_dict()
        summary = {k: v for k, v in self.summary.items() if k != "cost_history"}
        out = {"summary": summary, "points": self.points_table(), "stations": self.stations_table(),
               "observations": self.observations_table(), "scale_bars": self.scale_bars_table(),
               "solver": {"cost_history": self.summary["cost_history"]}}
        if self.options["snooping"]:
            out["rejected"] = self.rejected_table()
            summary["critical_w"] = self._core.critical_w
        if self.options["robust"] != "none":
            summary.update(robust=self.options["robust"], robust_k=self.options["robust_k"])
            out["downweighted"] = [
                {"station": r["station"], "point": r["point"], "component": k[2:], "factor": v,
                 "w": r[f"w_{k[2:]}"]}
                for r in out["observations"] for k, v in r.items() if k.startswith("f_") and v < 0.5]
        unchecked = _unchecked(out["observations"])
        summary["unchecked_observations"] = len(unchecked)
        out["unchecked"] = unchecked
        return out


def sheets(res: Dict[str, Any]) -> list:
    """The results workbook's sheets (issue 5 adds charts and formats)."""
    def table(name, rows, flatten=()):
        if not rows:
            return (name, ["id"], [])
        header = [k for k in rows[0] if k not in flatten]
        extra = []
        for k in flatten:
            if k in rows[0]:
                extra += [f"{k}_{i + 1}" for i in range(len(rows[0][k]))]
        return (name, header + extra, [[r.get(k) for k in header] + [x for k in flatten for x in r.get(k, [])]
                                       for r in rows])
    summary = [(k, v) for k, v in res["summary"].items()]
    keys = ["station", "point"] + sorted(set().union(*map(dict.keys, res["observations"])) - {"station", "point"})
    obs = [[r.get(k) for k in keys] for r in res["observations"]]
    return [
        ("Summary", ["key", "value"], summary),
        table("Points", res["points"], ("ellipsoid_mm", "ellipsoid_axes")),
        table("Stations", res["stations"], ("rotation",)),
        ("Observations", keys, obs),
        table("ScaleBars", res["scale_bars"]),
        ("Histogram", ["w", "count", "expected"], _histogram(res)),
    ] + ([table("Rejected", res["rejected"])] if res.get("rejected") else []) + (
        [table("Downweighted", res["downweighted"])] if res.get("downweighted") else [])


def _histogram(res: Dict[str, Any]) -> list:
    """Counts of the normalised residuals in bins of 0.25, and the counts
    N(0, 1) would give."""
    keys = [k for k in set().union(*map(dict.keys, res["observations"])) if k.startswith("w_")]
    w = np.array([v for r in res["observations"] for k in keys if (v := r.get(k)) is not None], float)
    edges = np.arange(-5.0, 5.01, 0.25)
    counts, _ = np.histogram(np.clip(w, -4.999, 4.999), edges)
    centres = (edges[:-1] + edges[1:]) / 2
    expected = len(w) * 0.25 * np.exp(-centres**2 / 2) / math.sqrt(2 * math.pi)
    return [[float(c), int(n), float(e)] for c, n, e in zip(centres, counts, expected)]


def charts(res: Dict[str, Any]) -> list:
    """The results workbook's charts: standard deviations along the track and
    the distribution of normalised residuals."""
    return [
        {"title": "standard deviations of the points along the track", "x": ("Points", "x_mm"),
         "y": [("Points", c, c) for c in ("sx_mm", "sy_mm", "sz_mm")], "x_title": "x, mm", "y_title": "mm"},
        {"title": "normalised residuals w", "type": "column", "x": ("Histogram", "w"),
         "y": [("Histogram", "count", "count"), ("Histogram", "expected", "N(0, 1)")], "x_title": "w",
         "y_title": "count"},
    ]


def simulate_rocket_sled(markers: int = 1000, spacing_m: float = 3.0, seed: int = 1, noise: float = 1.0,
                         repeats: int = 10, temporary_offset_m: float = 60.0,
                         tracker_range_m: float = 80.0) -> Dict[str, Any]:
    """[LiQuLi2020]'s field test as a network document (a dict of tables, as
    a JSON file holds it), with the truth in an extra table `truth`."""
    d = _core.simulate_rocket_sled(markers, spacing_m, seed, noise, repeats, temporary_offset_m=temporary_offset_m,
                                   tracker_range_m=tracker_range_m)
    names = {"total_station": "TM50", "laser_tracker": "AT402"}
    instruments = []
    for kind, u in zip(d["instrument_kind"], d["instrument_u"]):
        instruments.append({"id": names[kind], "kind": kind, "distance_a_mm": u[0], "distance_b_ppm": u[1],
                            "angle_arcsec": u[2] / ARCSEC, "point_a_mm": u[3], "point_b_ppm": u[4],
                            "coverage_k": 2, "hz_direction": "ccw"})
    ids = [i["id"] for i in instruments]
    stations = [{"id": s, "instrument": ids[i], "levelled": lev, "free_scale": fs}
                for s, i, lev, fs in zip(d["station_names"], d["station_instrument"], d["station_levelled"],
                                         d["station_free_scale"])]
    points = [{"id": p, "role": r} for p, r in zip(d["point_names"], d["point_role"])]
    observations = []
    for s, p, n, v in zip(d["obs_station"], d["obs_point"], d["obs_n"], d["obs_spherical"]):
        observations.append({"station": d["station_names"][s], "point": d["point_names"][p],
                             "hz_deg": v[0] / DEG, "v_deg": v[1] / DEG, "sd_mm": v[2], "n": n,
                             "s_hz_arcsec": v[3] / ARCSEC, "s_v_arcsec": v[4] / ARCSEC, "s_sd_mm": v[5]})
    bars = [{"id": f"SB{i + 1:02d}", "point_a": d["point_names"][a], "point_b": d["point_names"][b],
             "length_mm": length, "sigma_mm": sigma, "use": "check"}
            for i, (a, b, length, sigma) in enumerate(zip(d["bar_a"], d["bar_b"], d["bar_length"], d["bar_sigma"]))]
    markers_ids = [p["id"] for p in points if p["role"] == "marker"]
    truth = [{"id": p, "x_mm": x[0], "y_mm": x[1], "z_mm": x[2]} for p, x in zip(d["point_names"], d["truth_points"])]
    return {
        "instruments": instruments, "stations": stations, "points": points, "observations": observations,
        "scale_bars": bars,
        "settings": {"datum": "track", "first_point": markers_ids[0], "last_point": markers_ids[-1],
                     "weighting": "instrument", "earth_model": "sphere"},
        "truth": truth,
    }


def inject_blunders(doc: Dict[str, Any], observations: List[Dict[str, Any]], sizes,
                    min_redundancy: float = 0.3) -> tuple:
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
            o[f"{comp}_deg"] += size * inst["angle_arcsec"] / k / 3600
    return bad, [(observations[i]["station"], observations[i]["point"], c) for i, c in picks]
