"""Writing a network document as gama-local input (the package's
docstring says how metronet's terms become gama-local's)."""

from __future__ import annotations

import math
from typing import Any, Dict, List, Optional, Tuple

from ...errors import InputError, Problem
from . import ARCSEC_PER_CC


def _m(mm: float) -> str:
    """A length in metres, as gama-local states it."""
    return f"{mm / 1000.0:.15g}"


def _num(x: float) -> str:
    return f"{x:.15g}"


def _attrs(values: Dict[str, Any]) -> str:
    from xml.sax.saxutils import quoteattr

    return " ".join(f"{k}={quoteattr(str(v))}" for k, v in values.items())


def _element(tag: str, values: Dict[str, Any]) -> str:
    return f"<{tag} {_attrs(values)} />"


def _band(c: List[List[float]], band: int) -> str:
    """The upper band of `c` by rows, as gama-local's <cov-mat> text."""
    n = len(c)
    return "\n".join(" ".join(_num(c[i][j]) for j in range(i, min(i + band, n - 1) + 1)) for i in range(n))


class _Writer:
    """A network document written as gama-local input, with the problems
    (what gama-local cannot say) and warnings (what it leaves out) met."""

    def __init__(self, doc: Any, weights: Dict[Tuple[int, str], float]):
        self.doc = doc
        self.weights = weights
        self.problems: List[Problem] = []
        self.warnings: List[str] = []
        #: the network's angle sense: cw (left-handed) or ccw
        self.sense = "cw"

    def refuse(self, table: str, i: Optional[int], column: Optional[str], message: str) -> None:
        self.problems.append(self.doc.problem(table, i, column, message))

    def records(self, table: str) -> List[Any]:
        t = self.doc.tables.get(table)
        return [] if t is None else [r.values for r in t.records()]

    def text(self, settings: Dict[str, Any]) -> str:
        axes = {"2d": "xy", "1d": "z"}.get(settings["dimension"], "xyz")
        datum_points = any(p.get("datum") for p in self.records("points"))
        if settings["datum"] == "track" or (settings["datum"] == "free" and not datum_points):
            self.refuse("settings", None, "datum", "gama-local holds a network by fixed coordinates (the control "
                                                   "datum) or by constrained ones (datum points)")
        if settings["earth_model"] != "flat":
            self.refuse("settings", None, "earth_model", "gama-local's local networks are flat: earth_model flat")
        instruments = {r["id"]: r for r in self.records("instruments")}
        senses = {r.get("hz_direction") or "ccw" for r in instruments.values()}
        sense = self.sense = "cw" if senses == {"cw"} or len(senses) > 1 else "ccw"
        for i in range(len(self.records("scale_bars"))):
            self.refuse("scale_bars", i, None, "gama-local has no scale bars")
        stations = self.records("stations")
        by_id = {s["id"]: (i, s) for i, s in enumerate(stations)}
        for i, s in enumerate(stations):
            if not s.get("levelled"):
                self.refuse("stations", i, "levelled", "gama-local's stations are levelled")
            if not s.get("point"):
                self.refuse("stations", i, "point", "gama-local's stations stand on points: give the station's point")
            if s.get("free_scale"):
                self.refuse("stations", i, "free_scale", "gama-local has no station scale")
        centred = sorted({instruments[s["instrument"]].get("station_centring_mm") for s in stations
                          if s.get("point") and s["instrument"] in instruments} - {None})
        if centred:
            self.warnings.append(f"{self.doc.file}: gama-local puts its stations exactly on their points: the "
                                 f"centring ({', '.join(map(_num, centred))} mm) is not written")
        if settings["covariance"] == "none":
            self.warnings.append(f"{self.doc.file}: settings: covariance = none has no counterpart in gama-local, "
                                 "which always computes the covariance: written as sigma-act aposteriori (the "
                                 "default's)")
        lines = ['<?xml version="1.0" ?>', '<gama-local xmlns="http://www.gnu.org/software/gama/gama-local">',
                 f'<network axes-xy="en" angles="{"left-handed" if sense == "cw" else "right-handed"}">',
                 f"<description>written by metronet from {self.doc.file}</description>",
                 "<parameters " + _attrs({"sigma-apr": 1, "conf-pr": _num(settings["confidence"]),
                                          "sigma-act": "apriori" if settings["covariance"] == "a_priori"
                                          else "aposteriori"}) + " />",
                 "<points-observations>"]
        observed: List[Tuple[str, Dict[str, float], List[List[float]]]] = []
        for i, p in enumerate(self.records("points")):
            lines.append(self.point(i, p, axes, observed))
        readings = self.records("observations")
        for sid in by_id:
            i, s = by_id[sid]
            inst = instruments.get(s["instrument"], {})
            flip = (inst.get("hz_direction") or "ccw") != sense
            rows = [(k, r) for k, r in enumerate(readings) if r["station"] == sid]
            # One <obs> per direction set (the readings without hz in the first).
            turned = [any(r.get(f"hz_{u}") is not None for u in ("deg", "gon", "dms")) for _, r in rows]
            # The readings given no set first: the station's first set.
            sets: Dict[Any, List[Tuple[int, Dict[str, Any]]]] = {"": []}
            for (k, r), hz in zip(rows, turned):
                if hz:
                    sets.setdefault(r.get("set") or "", []).append((k, r))
            if not sets[""] and len(sets) > 1:
                del sets[""]
            first = next(iter(sets.values()))
            first.extend(row for row, hz in zip(rows, turned) if not hz)
            first.sort(key=lambda row: row[0])
            for n, members in enumerate(sets.values()):
                lines.append(f"<obs {_attrs({'from': s.get('point') or sid})}>")
                for k, r in members:
                    lines.extend(self.reading(k, r, s, flip))
                if n == 0:  # the station's angles, which no set's orientation sees
                    lines += [self.angle(k, a, flip) for k, a in enumerate(self.records("angles"))
                              if a["station"] == sid]
                lines.append("</obs>")
        dh = self.records("height_differences")
        if dh:
            lines.append("<height-differences>")
            lines += [_element("dh", {"from": d["from"], "to": d["to"], "val": _m(d["dh_mm"]),
                                       "stdev": _num(d["sigma_mm"])}) for d in dh]
            lines.append("</height-differences>")
        vecs = self.records("coordinate_differences")
        if vecs:
            lines.append("<vectors>")
            cov = [[0.0] * (3 * len(vecs)) for _ in range(3 * len(vecs))]
            for n, v in enumerate(vecs):
                lines.append(_element("vec", {"from": v["from"], "to": v["to"],
                                              **{f"d{k}": _m(v[f"d{k}_mm"]) for k in "xyz"}}))
                c = _covariance(v)
                for a in range(3):
                    for b in range(3):
                        cov[3 * n + a][3 * n + b] = c[a][b]
            lines += [f'<cov-mat dim="{len(cov)}" band="2">', _band(cov, 2), "</cov-mat>", "</vectors>"]
        if observed:
            lines.append("<coordinates>")
            size = sum(len(v) for _, v, _ in observed)
            cov = [[0.0] * size for _ in range(size)]
            start, at = 0, {}
            for pid, values, c in observed:
                lines.append(_element("point", {"id": pid, **{k: _m(x) for k, x in values.items()}}))
                for a in range(len(values)):
                    for b in range(len(values)):
                        cov[start + a][start + b] = c[a][b]
                at[pid] = (start, "".join(values))
                start += len(values)
            # Between control points known together (axes-xy "en": metronet's axes).
            for i, r in enumerate(self.records("control_covariances")):
                (a, axes_a), (b, axes_b) = at.get(r["point_a"], (0, "")), at.get(r["point_b"], (0, ""))
                if axes_a != "xyz" or axes_b != "xyz":
                    self.refuse("control_covariances", i, "point_a", "gama-local's observed coordinates take "
                                                                     "covariances between points weighted in x, y, z")
                    continue
                for j, k in enumerate("xyz"):
                    for m, n in enumerate("xyz"):
                        cov[a + j][b + m] = cov[b + m][a + j] = r[f"{k}{n}_mm2"]
            lines += [f'<cov-mat dim="{size}" band="{max(0, size - 1)}">', _band(cov, size - 1), "</cov-mat>",
                      "</coordinates>"]
        lines += ["</points-observations>", "</network>", "</gama-local>", ""]
        return "\n".join(lines)

    def point(self, i: int, p: Dict[str, Any], axes: str, observed: list) -> str:
        attrs: Dict[str, Any] = {"id": p["id"]}
        for k in axes:
            if p.get(f"{k}_mm") is not None:
                attrs[k] = _m(p[f"{k}_mm"])
        sigma = {k: p.get("sigma_mm") if p.get(f"sigma_{k}_mm") is None else p[f"sigma_{k}_mm"] for k in axes}
        if p.get("role") != "control":
            sigma = {k: None for k in axes}
        fixed = "".join(k for k in axes if sigma[k] == 0)
        weighted = "".join(k for k in axes if sigma[k])
        if fixed and fixed not in ("xy", "z", "xyz"):
            self.refuse("points", i, "sigma_x_mm", "gama-local fixes x and y together (fix=\"xy\")")
        adjusted = "".join(k for k in axes if k not in fixed)
        if adjusted and adjusted not in ("xy", "z", "xyz"):
            self.refuse("points", i, "sigma_x_mm", "gama-local adjusts x and y together")
        if fixed:
            attrs["fix"] = fixed
        if adjusted:
            # A datum point's coordinates are gama-local's constrained ones.
            attrs["adj"] = adjusted.upper() if p.get("datum") else adjusted
        if weighted:
            c = _covariance(p) if "sigma_xy_mm2" in p and p["sigma_xy_mm2"] is not None else [
                [float(sigma[a] or 0.0) ** 2 if a == b else 0.0 for b in weighted] for a in weighted]
            observed.append((p["id"], {k: p[f"{k}_mm"] for k in weighted}, c))
        return _element("point", attrs)

    def angle(self, k: int, a: Dict[str, Any], flip: bool) -> str:
        """An angles row as an <angle> (bs: from, fs: to) in the network's sense."""
        value = next((u, a[f"angle_{u}"]) for u in ("gon", "dms", "deg") if a.get(f"angle_{u}") is not None)
        text, stdev = self.angle_text("angles", k, "angle", value, self.weights[(k, "angle")], flip)
        return _element("angle", {"bs": a["from"], "fs": a["to"], "val": text, "stdev": stdev})

    def angle_text(self, table: str, k: int, comp: str, value: Tuple[str, Any], sigma_rad: float,
                   turn: bool) -> Tuple[str, str]:
        """An angle (unit, value) and its sigma as gama-local's val and stdev:
        gon and cc, or d-m-s text and arc seconds; `turn`ed into the
        network's sense (refused for d-m-s text, row `k` of `table`)."""
        sigma = sigma_rad * 180.0 / math.pi * 3600.0
        unit, v = value
        if unit == "dms":
            if turn:
                self.refuse(table, k, f"{comp}_dms", "a d-m-s angle turning the other way than the network's: give "
                                                    "it in gon or degrees")
            return str(v), _num(sigma)
        gon = v if unit == "gon" else v * 400.0 / 360.0
        return f"{((-gon) % 400.0 if turn else gon):.15g}", _num(sigma / ARCSEC_PER_CC)

    def reading(self, k: int, r: Dict[str, Any], station: Dict[str, Any], flip: bool) -> List[str]:
        out = []
        target = {"to": r["point"]}
        raised = dict(target)
        if station.get("instrument_height_mm"):
            raised["from_dh"] = _m(station["instrument_height_mm"])
        if r.get("target_height_mm"):
            raised["to_dh"] = _m(r["target_height_mm"])
        for comp, tag in (("hz", "direction"), ("az", "azimuth"), ("v", "z-angle")):
            value = next(((u, r[f"{comp}_{u}"]) for u in ("gon", "dms", "deg") if r.get(f"{comp}_{u}") is not None),
                          None)
            if value is None:
                continue
            # Turned into the network's sense: an instrument's directions
            # read the other way, the azimuths (clockwise) in a
            # counter-clockwise network.
            turn = (flip and comp == "hz") or (comp == "az" and self.sense == "ccw")
            text, stdev = self.angle_text("observations", k, comp, value, self.weights[(k, comp)], turn)
            out.append(_element(tag, {**(raised if comp == "v" else target), "val": text, "stdev": stdev}))
        for comp, tag in (("sd", "s-distance"), ("hd", "distance")):
            if r.get(f"{comp}_mm") is not None:
                attrs = raised if comp == "sd" else target
                out.append(_element(tag, {**attrs, "val": _m(r[f"{comp}_mm"]), "stdev": _num(self.weights[(k, comp)])}))
        if any(r.get(f"{c}_mm") is not None for c in "xyz"):
            self.refuse("observations", k, "x_mm", "gama-local has no Cartesian readings")
        return out


def _covariance(r: Dict[str, Any]) -> List[List[float]]:
    """The 3x3 covariance of a row's sigma_x_mm .. and sigma_xy_mm2 ..."""
    s = [r[f"sigma_{k}_mm"] for k in "xyz"]
    c = [[s[a] * s[b] if a == b else 0.0 for b in range(3)] for a in range(3)]
    for (a, b), key in (((0, 1), "sigma_xy_mm2"), ((0, 2), "sigma_xz_mm2"), ((1, 2), "sigma_yz_mm2")):
        c[a][b] = c[b][a] = r.get(key) or 0.0
    return c


def write(network: Any, doc: Any) -> Tuple[str, List[str]]:
    """A network document `doc` (io.tables.Document) and its network
    (`metronet.network.Network`, checked by the core) as gama-local input
    text, and the warnings met; InputError with every problem (what
    gama-local cannot say), located in the document."""
    weights = network._core.weights(doc.settings())
    keys = zip(weights.column("observation"), weights.column("component"), weights.column("sigma"))
    w = _Writer(doc, {(int(o), c): s for o, c, s in keys})
    text = w.text(doc.resolved("network"))
    if w.problems:
        raise InputError(f"{doc.file}: {len(w.problems)} problem(s): gama-local cannot say them", w.problems)
    return text, w.warnings
