"""Reading gama-local input into a network document (the package's
docstring says how gama-local's terms become metronet's)."""

from __future__ import annotations

import math
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Collection, Dict, List, Optional, Tuple

from ...errors import InputError, Problem
from . import ARCSEC_PER_CC, AXES, CENTRING_MM, DMS, INSTRUMENT, SENSE

#: What gama-local defines, per element: the attributes read, and those
#: passed over (they change no adjusted value here).
NETWORK = {"axes-xy", "angles", "xmlns"}
PARAMETERS = {"sigma-apr", "conf-pr", "tol-abs", "sigma-act", "algorithm", "cov-band",
              "update-constrained-coordinates", "latitude", "ellipsoid"}
#: gama-local's default tol-abs, mm: an observation whose absolute term
#: (observed less computed from the coordinates) exceeds it is left out.
TOL_ABS_MM = 1000.0
DEFAULTS = {"direction-stdev", "angle-stdev", "zenith-angle-stdev", "azimuth-stdev", "distance-stdev"}
OBSERVATION = {"from", "to", "val", "stdev", "from_dh", "to_dh", "extern"}
#: gama-local's <angle> attributes: read at `from`, from `bs` to `fs`
#: (horizontal: the heights move nothing).
ANGLE = {"from", "bs", "fs", "val", "stdev", "from_dh", "bs_dh", "fs_dh", "extern"}


@dataclass
class Element:
    """One XML element: its tag, attributes, line, children and text."""

    tag: str
    attrs: Dict[str, str]
    line: int
    children: List[Element] = field(default_factory=list)
    text: str = ""


def parse(text: str, name: str) -> Element:
    """The element tree of an XML document, each element with its line."""
    parser = xml.parsers.expat.ParserCreate()
    root = Element("", {}, 0)
    stack = [root]

    def start(tag: str, attrs: Dict[str, str]) -> None:
        e = Element(tag, attrs, parser.CurrentLineNumber)
        stack[-1].children.append(e)
        stack.append(e)

    def end(tag: str) -> None:
        stack.pop()

    def data(s: str) -> None:
        stack[-1].text += s

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = data
    try:
        parser.Parse(text, True)
    except xml.parsers.expat.ExpatError as e:
        raise InputError(f"{name}: not an XML document",
                         [Problem(str(e), file=name, row=e.lineno, row_label="line")]) from None
    return root


class _Reader:
    """What one gama-local document says, with the problems found in it."""

    def __init__(self, name: str):
        self.name = name
        self.problems: List[Problem] = []
        self.warnings: List[str] = []

    def problem(self, e: Element, message: str, attribute: Optional[str] = None) -> None:
        self.problems.append(Problem(f"<{e.tag}>: {message}", file=self.name, row=e.line, column=attribute,
                                     row_label="line"))

    def number(self, e: Element, key: str, required: bool = True) -> Optional[float]:
        text = e.attrs.get(key)
        if text is None:
            if required:
                self.problem(e, f"no {key}", key)
            return None
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            self.problem(e, f"{key} '{text.strip()}' is not a number", key)
            return None
        return value

    def known(self, e: Element, allowed: Collection[str]) -> None:
        for key in e.attrs:
            if key not in allowed:
                self.problem(e, f"attribute '{key}' is not one gama-local defines here", key)


@dataclass
class _Point:
    id: str
    line: int
    xyz: List[Optional[float]]
    fixed: str = ""
    adjusted: str = ""
    #: adj in capitals: a datum point of a free network
    constrained: bool = False
    observed: Dict[str, float] = field(default_factory=dict)
    covariance: Dict[Tuple[str, str], float] = field(default_factory=dict)


def _cov(r: _Reader, e: Element, dim: int) -> Optional[List[List[float]]]:
    """A gama-local <cov-mat dim band>: the upper band by rows, as a full matrix."""
    size, band = r.number(e, "dim"), r.number(e, "band")
    if size is None or band is None:
        return None
    if int(size) != dim:
        r.problem(e, f"dim {int(size)} for {dim} values", "dim")
        return None
    try:
        values = [float(v) for v in e.text.split()]
    except ValueError:
        r.problem(e, "a value that is not a number")
        return None
    b = int(band)
    expected = sum(min(b, dim - 1 - i) + 1 for i in range(dim))
    if len(values) != expected:
        r.problem(e, f"{len(values)} values; dim {dim} and band {b} take {expected}")
        return None
    c = [[0.0] * dim for _ in range(dim)]
    it = iter(values)
    for i in range(dim):
        for j in range(i, min(i + b, dim - 1) + 1):
            c[i][j] = c[j][i] = next(it)
    return c


class _Document(_Reader):
    """A gama-local document read into a network document's tables."""

    def __init__(self, name: str, root: Element):
        super().__init__(name)
        self.points: Dict[str, _Point] = {}
        self.defaults: Dict[str, List[float]] = {}
        self.stations: List[Dict[str, Any]] = []
        # How many direction sets each station has read.
        self.sets: Dict[str, int] = {}
        self.observations: List[Dict[str, Any]] = []
        self.height_differences: List[Dict[str, Any]] = []
        self.angles: List[Dict[str, Any]] = []
        self.control_covariances: List[Dict[str, Any]] = []
        self.coordinate_differences: List[Dict[str, Any]] = []
        self.settings: Dict[str, Any] = {}
        self.three_d = False
        self.tol_abs = TOL_ABS_MM
        #: gama-local's sigma-apr (mm): a height difference without stdev
        #: has sigma-apr sqrt(dist in km)
        self.sigma_apr = 10.0
        #: each observation's line, by id() of its row
        self.lines: Dict[Tuple[int, str], int] = {}
        gama = [e for e in root.children if e.tag == "gama-local"]
        if not gama:
            raise InputError(f"{name}: not a gama-local document (its root element is not <gama-local>)")
        networks = [e for e in gama[0].children if e.tag == "network"]
        if len(networks) != 1:
            raise InputError(f"{name}: a gama-local document holds one <network>, this {len(networks)}")
        net = networks[0]
        self.known(net, NETWORK)
        axes = net.attrs.get("axes-xy", "ne").strip()
        sense = net.attrs.get("angles", "left-handed").strip()
        if axes not in AXES:
            self.problem(net, f"axes-xy '{axes}': one of {', '.join(AXES)}", "axes-xy")
        if sense not in SENSE:
            self.problem(net, f"angles '{sense}': left-handed or right-handed", "angles")
        self.axes = AXES.get(axes, AXES["en"])
        self.sense = SENSE.get(sense, "ccw")
        for e in net.children:
            if e.tag == "description":
                continue
            elif e.tag == "parameters":
                self.parameters(e)
            elif e.tag == "points-observations":
                self.section(e)
            else:
                self.problem(e, "not an element gama-local's <network> holds")

    # -- the frame ---------------------------------------------------------

    def plan(self, gx: float, gy: float) -> Tuple[float, float]:
        """metronet's (x, y), east and north, of gama-local's (x, y)."""
        (a, b), (c, d) = self.axes
        return a * gx + b * gy, c * gx + d * gy

    def turn(self, c: List[List[float]], axes: str) -> List[List[float]]:
        """A covariance of gama-local coordinates `axes` ('xy', 'z' or
        'xyz': plan axes come together) in metronet's axes, the same set in
        metronet's order: rows and columns permuted and signed."""
        rows = []
        for k in axes:
            if k == "z":
                rows.append({"z": 1.0})
            else:
                row = self.axes["xy".index(k)]
                rows.append({g: float(s) for g, s in zip("xy", row) if s})
        # metronet axis k of rows[k]: A[k][j] over gama's given axes j.
        a = [[rows[k].get(g, 0.0) for g in axes] for k in range(len(axes))]
        return [[sum(a[i][p] * c[p][q] * a[j][q] for p in range(len(axes)) for q in range(len(axes)))
                 for j in range(len(axes))] for i in range(len(axes))]

    def metronet_axes(self, axes: str) -> str:
        """The metronet axes that gama-local's `axes` (in order) become."""
        out = ""
        for k in axes:
            if k == "z":
                out += "z"
            else:
                row = [r for r in range(2) if self.axes[r]["xy".index(k)]]
                out += "xy"[row[0]]
        return out

    # -- sections ----------------------------------------------------------

    def parameters(self, e: Element) -> None:
        self.known(e, PARAMETERS)
        for key in ("latitude", "ellipsoid"):
            if key in e.attrs:
                self.problem(e, f"{key}: gama-local's geodetic corrections are not modelled; metronet's "
                                "plan is flat here", key)
        confidence = self.number(e, "conf-pr", required=False)
        if confidence is not None:
            self.settings["confidence"] = confidence
        sigma_apr = self.number(e, "sigma-apr", required=False)
        if sigma_apr is not None and sigma_apr <= 0:
            self.problem(e, f"sigma-apr {sigma_apr:g}: a standard deviation is > 0", "sigma-apr")
        elif sigma_apr is not None:
            self.sigma_apr = sigma_apr
        tol = self.number(e, "tol-abs", required=False)
        if tol is not None and tol < 0:
            self.problem(e, f"tol-abs {tol:g}: a tolerance is >= 0", "tol-abs")
        elif tol is not None:
            self.tol_abs = tol
        act = e.attrs.get("sigma-act", "aposteriori").strip()
        if act not in ("aposteriori", "apriori"):
            self.problem(e, f"sigma-act '{act}': aposteriori or apriori", "sigma-act")
        self.settings["covariance"] = "a_priori" if act == "apriori" else "a_posteriori"

    def section(self, e: Element) -> None:
        self.known(e, DEFAULTS)
        for key in DEFAULTS:
            if key in e.attrs:
                try:
                    values = [float(v) for v in e.attrs[key].split()]
                except ValueError:
                    values = []
                if not 1 <= len(values) <= (3 if key == "distance-stdev" else 1):
                    self.problem(e, f"{key} '{e.attrs[key]}' is not a standard deviation"
                                    f"{' (a, or a b c: a + b D^c, D in km)' if key == 'distance-stdev' else ''}",
                                 key)
                self.defaults[key] = values
        for c in e.children:
            handler = {"point": self.point, "obs": self.obs, "height-differences": self.dh,
                       "vectors": self.vectors, "coordinates": self.coordinates}.get(c.tag)
            if handler:
                handler(c)
            else:
                self.problem(c, "not an element gama-local's <points-observations> holds")

    def point(self, e: Element) -> None:
        self.known(e, ("id", "x", "y", "z", "fix", "adj"))
        pid = e.attrs.get("id", "").strip()
        if not pid:
            self.problem(e, "no id", "id")
            return
        # A point's attributes may be spread over several <point>s.
        p = self.points.setdefault(pid, _Point(pid, e.line, [None, None, None]))
        for k, value in zip("xyz", (self.number(e, k, required=False) for k in "xyz")):
            before = p.xyz["xyz".index(k)]
            if value is not None and before is not None and value != before:
                self.problem(e, f"point {pid}: {k} {value:g}, and {before:g} before (line {p.line})", k)
            elif value is not None:
                p.xyz["xyz".index(k)] = value
        for key in ("fix", "adj"):
            letters = e.attrs.get(key, "").strip()
            if letters and letters.lower() not in ("xy", "z", "xyz"):
                self.problem(e, f"{key} '{letters}': xy, z or xyz (capitals: constrained)", key)
                continue
            if key == "fix":
                p.fixed = "".join(k for k in "xyz" if k in p.fixed + letters.lower())
            else:
                p.adjusted = "".join(k for k in "xyz" if k in p.adjusted + letters.lower())
                if letters not in (letters.lower(), letters.upper()):
                    self.problem(e, f"adj '{letters}': some coordinates constrained and some not; metronet's datum "
                                    "points take all of a point's", key)
                p.constrained |= bool(letters) and letters == letters.upper()

    def sigma(self, e: Element, default: str, angle: bool, length_m: Optional[float] = None
              ) -> Optional[float]:
        """The observation's standard deviation in arcsec or mm: its stdev or
        the section's default (a distance's a + b D^c, D in km)."""
        stdev = self.number(e, "stdev", required=False)
        if stdev is None:
            model = self.defaults.get(default)
            if not model:
                self.problem(e, f"no stdev and no {default} in <points-observations>", "stdev")
                return None
            # a, or a b, or a b c; b defaults to 0 and c to 1.
            a, b, c = model[0], (model[1:2] or [0.0])[0], (model[2:3] or [1.0])[0]
            stdev = a + b * (length_m / 1000.0) ** c if length_m is not None else a
        if stdev <= 0:
            self.problem(e, f"stdev {stdev}: a standard deviation is > 0", "stdev")
            return None
        if angle and not DMS.match(e.attrs.get("val", "").strip()):
            return stdev * ARCSEC_PER_CC
        return stdev

    def angle(self, e: Element) -> Optional[Tuple[str, Any]]:
        """An angle's column suffix and value: gon, or d-m-s text."""
        text = e.attrs.get("val", "").strip()
        if DMS.match(text):
            return "dms", text
        value = self.number(e, "val")
        return None if value is None else ("gon", value)

    def obs(self, e: Element) -> None:
        self.known(e, ("from", "orientation"))
        if "orientation" in e.attrs:
            self.problem(e, "a given orientation is not read: metronet adjusts each set's orientation",
                         "orientation")
        station = e.attrs.get("from", "").strip()
        kinds = [c.tag for c in e.children]
        if not station:
            self.problem(e, "a set without a standpoint (from)")
            return
        seen = sum(1 for s in self.stations if s["point"] == station)
        sid = station if not seen else f"{station}-{seen + 1}"
        heights = set()
        rows: List[Dict[str, Any]] = []
        angles: List[Dict[str, Any]] = []
        latest: Dict[Tuple[str, float], List[Dict[str, Any]]] = {}
        for c in e.children:
            if c.tag == "angle":
                self.read_angle(c, station, sid, angles)
                continue
            if c.tag == "cov-mat":
                self.problem(c, "correlated observations of a set are not read; give each its stdev")
                continue
            if c.tag not in ("direction", "azimuth", "distance", "s-distance", "z-angle"):
                self.problem(c, "not an observation gama-local's <obs> holds")
                continue
            self.known(c, OBSERVATION)
            if c.attrs.get("from", station).strip() != station:
                self.problem(c, f"from {c.attrs['from']} in a set from {station}: give it a set of its own",
                             "from")
                continue
            to = c.attrs.get("to", "").strip()
            if not to:
                self.problem(c, "no to", "to")
                continue
            self.three_d |= c.tag in ("s-distance", "z-angle")
            # Heights move slope distances and zenith angles only.
            target = 0.0
            if c.tag in ("s-distance", "z-angle"):
                heights.add(self.number(c, "from_dh", required=False) or 0.0)
                target = self.number(c, "to_dh", required=False) or 0.0
            if c.tag in ("direction", "azimuth", "z-angle"):
                a = self.angle(c)
                default = {"direction": "direction-stdev", "azimuth": "azimuth-stdev"}.get(c.tag, "zenith-angle-stdev")
                sd = self.sigma(c, default, True)
                if a is None or sd is None:
                    continue
                comp = {"direction": "hz", "azimuth": "az"}.get(c.tag, "v")
                if comp == "az" and self.sense == "ccw":
                    # metronet's azimuths turn clockwise from north.
                    if a[0] == "dms":
                        self.problem(c, "a counter-clockwise azimuth in d-m-s: give it in gon", "val")
                        continue
                    a = ("gon", (-a[1]) % 400.0)
                values = {f"{comp}_{a[0]}": a[1], f"sigma_{comp}_arcsec": sd}
                # A reading has one horizontal angle: a direction or an azimuth.
                taken = ["hz_gon", "hz_dms", "az_gon", "az_dms"] if comp != "v" else ["v_gon", "v_dms"]
            else:
                length = self.number(c, "val")
                if length is None:
                    continue
                sd = self.sigma(c, "distance-stdev", False, length)
                if sd is None:
                    continue
                comp = "hd" if c.tag == "distance" else "sd"
                values = {f"{comp}_mm": length * 1000.0, f"sigma_{comp}_mm": sd}
                taken = ["hd_mm", "sd_mm"]
            # The first reading of this target that lacks the component
            # (whatever the order the set lists them in).
            same = latest.setdefault((to, target), [])
            row = next((r for r in same if not any(k in r for k in taken)), None)
            if row is None:
                row = {"station": sid, "point": to}
                if target:
                    row["target_height_mm"] = target * 1000.0
                rows.append(row)
                same.append(row)
            row.update(values)
            self.lines[(id(row), comp)] = c.line
        if len(heights) > 1:
            self.problem(e, f"instrument heights (from_dh) {', '.join(map(str, sorted(heights)))} in one set: "
                            "a station has one")
        height = next(iter(heights), 0.0) * 1000.0
        # Another set from a standpoint already read, at the same height: a
        # direction set of that station, with an orientation of its own.
        same = [t for t in self.stations if t["point"] == station and t.get("instrument_height_mm", 0.0) == height]
        if same:
            t = same[0]
            # (a set without directions turns nothing: its readings are the station's)
            self.sets[t["id"]] = self.sets.get(t["id"], 1) + ("direction" in kinds)
            for row in rows:
                row.update(station=t["id"], **({"set": str(self.sets[t["id"]])} if "direction" in kinds else {}))
            for a in angles:
                a["station"] = t["id"]
        else:
            # (without directions: a station no reading orients)
            s: Dict[str, Any] = {"id": sid, "instrument": INSTRUMENT, "levelled": True, "point": station}
            if height:
                s["instrument_height_mm"] = height
            self.stations.append(s)
        self.observations.extend(rows)
        self.angles.extend(angles)

    def read_angle(self, c: Element, station: str, sid: str, angles: List[Dict[str, Any]]) -> None:
        """An <angle> of the set from `station` (metronet station `sid`):
        a row of the angles table."""
        self.known(c, ANGLE)
        if c.attrs.get("from", station).strip() != station:
            self.problem(c, f"from {c.attrs['from']} in a set from {station}: give it a set of its own", "from")
            return
        ends = [c.attrs.get(k, "").strip() for k in ("bs", "fs")]
        for k, v in zip(("bs", "fs"), ends):
            if not v:
                self.problem(c, f"no {k}", k)
        a, sd = self.angle(c), self.sigma(c, "angle-stdev", True)
        if not all(ends) or a is None or sd is None:
            return
        row = {"station": sid, "from": ends[0], "to": ends[1], f"angle_{a[0]}": a[1], "sigma_angle_arcsec": sd}
        angles.append(row)
        self.lines[(id(row), "angle")] = c.line

    def dh(self, e: Element) -> None:
        self.known(e, ())
        self.three_d = True
        for c in e.children:
            if c.tag != "dh":
                self.problem(c, "correlated height differences are not read; give each its stdev"
                             if c.tag == "cov-mat" else "not an element gama-local's <height-differences> holds")
                continue
            self.known(c, ("from", "to", "val", "stdev", "dist", "extern"))
            value, stdev = self.number(c, "val"), self.number(c, "stdev", required=False)
            if stdev is None:
                dist = self.number(c, "dist", required=False)
                if dist is None:
                    self.problem(c, "no stdev and no dist (km) to give it sigma-apr sqrt(dist)", "stdev")
                elif dist <= 0:
                    self.problem(c, f"dist {dist:g}: a levelling line's length is > 0", "dist")
                else:
                    stdev = self.sigma_apr * math.sqrt(dist)
            ends = [c.attrs.get(k, "").strip() for k in ("from", "to")]
            if not all(ends):
                self.problem(c, "a height difference needs from and to")
            elif value is not None and stdev is not None:
                self.height_differences.append({"from": ends[0], "to": ends[1], "dh_mm": value * 1000.0,
                                                "sigma_mm": stdev})
                self.lines[(id(self.height_differences[-1]), "dh")] = c.line

    def vectors(self, e: Element) -> None:
        self.known(e, ())
        self.three_d = True
        vecs = [c for c in e.children if c.tag == "vec"]
        covs = [c for c in e.children if c.tag == "cov-mat"]
        for c in e.children:
            if c.tag not in ("vec", "cov-mat"):
                self.problem(c, "not an element gama-local's <vectors> holds")
        if len(covs) != 1:
            self.problem(e, "vectors need their <cov-mat> (one per <vectors>)")
            return
        cov = _cov(self, covs[0], 3 * len(vecs))
        if cov is None:
            return
        for i, v in enumerate(vecs):
            self.known(v, ("from", "to", "dx", "dy", "dz", "from_dh", "to_dh"))
            for key in ("from_dh", "to_dh"):
                if self.number(v, key, required=False):
                    self.problem(v, f"{key}: a vector's heights are not read", key)
            cross = [cov[3 * i + a][j] for a in range(3) for j in range(len(cov)) if j // 3 != i]
            if any(cross):
                self.problem(covs[0], f"covariances between vector {i + 1} and the others: each vector is "
                                      "read with its own 3x3 covariance")
            d = [self.number(v, k) for k in ("dx", "dy", "dz")]
            ends = [v.attrs.get(k, "").strip() for k in ("from", "to")]
            if None in d or not all(ends):
                if not all(ends):
                    self.problem(v, "a vector needs from and to")
                continue
            x, y = self.plan(d[0], d[1])  # type: ignore[arg-type]
            turned = self.turn([r[3 * i:3 * i + 3] for r in cov[3 * i:3 * i + 3]], "xyz")
            if min(turned[k][k] for k in range(3)) <= 0:
                self.problem(covs[0], f"vector {i + 1}: a variance <= 0")
                continue
            row = {"from": ends[0], "to": ends[1], "dx_mm": x * 1000.0, "dy_mm": y * 1000.0,
                   "dz_mm": d[2] * 1000.0}  # type: ignore[operator]
            for k, axis in enumerate("xyz"):
                row[f"sigma_{axis}_mm"] = math.sqrt(turned[k][k])
            row.update(sigma_xy_mm2=turned[0][1], sigma_xz_mm2=turned[0][2], sigma_yz_mm2=turned[1][2])
            self.coordinate_differences.append(row)
            self.lines[(id(row), "d")] = v.line

    def coordinates(self, e: Element) -> None:
        self.known(e, ())
        given = [c for c in e.children if c.tag == "point"]
        covs = [c for c in e.children if c.tag == "cov-mat"]
        for c in e.children:
            if c.tag not in ("point", "cov-mat"):
                self.problem(c, "not an element gama-local's <coordinates> holds")
        axes = []
        for c in given:
            self.known(c, ("id", "x", "y", "z"))
            axes.append("".join(k for k in "xyz" if k in c.attrs))
        if len(covs) != 1:
            self.problem(e, "observed coordinates need their <cov-mat> (one per <coordinates>)")
            return
        cov = _cov(self, covs[0], sum(map(len, axes)))
        if cov is None:
            return
        starts = [sum(map(len, axes[:k])) for k in range(len(axes))]
        ids = [c.attrs.get("id", "").strip() for c in given]
        # Covariances between two points known in x, y and z: a control_covariances row each.
        for a in range(len(given)):
            for b in range(a + 1, len(given)):
                cross = [row[starts[b]:starts[b] + len(axes[b])] for row in cov[starts[a]:starts[a] + len(axes[a])]]
                if not any(v for row in cross for v in row):
                    continue
                if axes[a] != "xyz" or axes[b] != "xyz":
                    self.problem(covs[0], f"covariances between points {ids[a]} and {ids[b]}: read only between "
                                          "points observed in x, y and z")
                    continue
                turned = self.turn(cross, "xyz")
                self.control_covariances.append({"point_a": ids[a], "point_b": ids[b], **{
                    f"{k}{m}_mm2": turned[i][j] for i, k in enumerate("xyz") for j, m in enumerate("xyz")}})
        for c, ax, start in zip(given, axes, starts):
            n = len(ax)
            if ax not in ("xy", "z", "xyz"):
                self.problem(c, f"observed coordinates {', '.join(ax)}: x and y come together (xy, z or xyz)")
                continue
            block = [row[start:start + n] for row in cov[start:start + n]]
            pid = c.attrs.get("id", "").strip()
            if not pid:
                self.problem(c, "no id", "id")
                continue
            # A point may exist only here: its observed coordinates adjusted.
            p = self.points.setdefault(pid, _Point(pid, c.line, [None, None, None], adjusted=ax))
            values = {k: self.number(c, k) for k in ax}
            if None in values.values():
                continue
            xy = self.plan(values.get("x", 0.0), values.get("y", 0.0))  # type: ignore[arg-type]
            mine = ax  # the same axes in metronet's frame, in its order (turn)
            turned = self.turn(block, ax)
            if min(turned[i][i] for i in range(n)) <= 0:
                self.problem(covs[0], f"point {pid}: a variance <= 0")
                continue
            for i, k in enumerate(mine):
                value = xy["xy".index(k)] if k != "z" else values["z"]
                p.observed[k] = value * 1000.0  # type: ignore[operator]
                for j, m in enumerate(mine):
                    p.covariance[(k, m)] = turned[i][j]
            if "z" in ax:
                self.three_d = True

    # -- the document ------------------------------------------------------

    def given(self, pid: str, axes: str) -> Optional[List[float]]:
        """A point's coordinates `axes` as given in the file, metronet's
        frame, mm; None unless all are given."""
        p = self.points.get(pid)
        if p is None or any(p.xyz["xyz".index(k)] is None for k in axes):
            return None
        gx, gy, gz = p.xyz
        x, y = self.plan(gx, gy) if gx is not None and gy is not None else (math.nan, math.nan)
        out = {"x": x * 1000.0, "y": y * 1000.0, "z": gz * 1000.0 if gz is not None else math.nan}
        values = [out[k] for k in axes]
        return None if any(math.isnan(v) for v in values) else values

    def tolerance(self) -> None:
        """gama-local's tol-abs: leave out each length, height difference or
        vector whose absolute term, computed from coordinates the file
        gives, exceeds it (gama-local computes the rest from approximate
        coordinates; metronet's w-test finds them)."""
        def beyond(key: Tuple[int, str], what: str, term: float) -> bool:
            if abs(term) <= self.tol_abs:
                return False
            self.warnings.append(f"{self.name}, line {self.lines[key]}: {what} differs from the coordinates given by "
                                 f"{term:.1f} mm, beyond tol-abs {self.tol_abs:g} mm: left out, as gama-local "
                                 "leaves it out")
            return True

        heights = {s["id"]: s.get("instrument_height_mm", 0.0) for s in self.stations}
        points = {s["id"]: s["point"] for s in self.stations}
        for r in self.observations:
            for comp, axes in (("hd", "xy"), ("sd", "xyz")):
                a, b = self.given(points[r["station"]], axes), self.given(r["point"], axes)
                if f"{comp}_mm" not in r or a is None or b is None:
                    continue
                if comp == "sd":
                    a[2] += heights[r["station"]]
                    b[2] += r.get("target_height_mm", 0.0)
                computed = math.dist(a, b)
                if beyond((id(r), comp), f"{'horizontal' if comp == 'hd' else 'slope'} distance "
                                         f"{r['station']} -> {r['point']}", r[f"{comp}_mm"] - computed):
                    del r[f"{comp}_mm"], r[f"sigma_{comp}_mm"]
        self.observations = [r for r in self.observations if set(r) - {"station", "point", "target_height_mm"}]
        kept = []
        for d in self.height_differences:
            a, b = self.given(d["from"], "z"), self.given(d["to"], "z")
            if a is None or b is None or not beyond((id(d), "dh"), f"height difference {d['from']} -> {d['to']}",
                                                    d["dh_mm"] - (b[0] - a[0])):
                kept.append(d)
        self.height_differences = kept
        kept = []
        for v in self.coordinate_differences:
            a, b = self.given(v["from"], "xyz"), self.given(v["to"], "xyz")
            term = max((abs(v[f"d{k}_mm"] - (b[i] - a[i])) for i, k in enumerate("xyz")), default=0.0) \
                if a is not None and b is not None else 0.0
            if not beyond((id(v), "d"), f"vector {v['from']} -> {v['to']}", term):
                kept.append(v)
        self.coordinate_differences = kept

    def settle_points(self) -> None:
        """Each point as all its <point>s say: fix before adj (gama-local),
        every fixed coordinate given."""
        for p in self.points.values():
            p.adjusted = "".join(k for k in p.adjusted if k not in p.fixed)
            missing = [k for k in p.fixed if p.xyz["xyz".index(k)] is None]
            if missing:
                self.problems.append(Problem(f"point {p.id}: fix=\"{p.fixed}\" without {', '.join(missing)}",
                                             file=self.name, row=p.line, row_label="line"))
            self.three_d |= "z" in p.fixed + p.adjusted

    def undeclared(self) -> None:
        """Leave out, with a warning, what reads a point no <point> declares
        (gama-local drops it too)."""
        def known(*ids: str) -> bool:
            return all(i in self.points for i in ids)

        def dropped(line: int, what: str, ids) -> None:
            missing = [i for i in ids if i not in self.points]
            self.warnings.append(f"{self.name}, line {line}: {what} of undeclared point {', '.join(missing)}: left "
                                 "out, as gama-local leaves it out")

        sets = {s["id"]: s["point"] for s in self.stations}
        kept = []
        for r in self.observations:
            ends = (sets[r["station"]], r["point"])
            if known(*ends):
                kept.append(r)
            else:
                line = min(v for (i, _), v in self.lines.items() if i == id(r))
                dropped(line, f"a reading {ends[0]} -> {ends[1]}", ends)
        self.observations = kept
        angles = []
        for a in self.angles:
            ends = (sets[a["station"]], a["from"], a["to"])
            if known(*ends):
                angles.append(a)
            else:
                dropped(self.lines[(id(a), "angle")], f"an angle at {ends[0]}", ends)
        self.angles = angles
        used = {r["station"] for r in kept} | {a["station"] for a in self.angles}
        self.stations = [s for s in self.stations if s["id"] in used or known(s["point"])]
        for name, key in (("height_differences", "dh"), ("coordinate_differences", "d")):
            rows = []
            for r in getattr(self, name):
                if known(r["from"], r["to"]):
                    rows.append(r)
                else:
                    dropped(self.lines[(id(r), key)], name.replace("_", " ")[:-1], (r["from"], r["to"]))
            setattr(self, name, rows)

    def document(self) -> Dict[str, Any]:
        self.settle_points()
        self.undeclared()
        self.tolerance()
        read = {r["point"] for r in self.observations} | {s["point"] for s in self.stations}
        read |= {a["from"] for a in self.angles} | {a["to"] for a in self.angles}
        for t in (self.height_differences, self.coordinate_differences):
            read |= {r["from"] for r in t} | {r["to"] for r in t}
        read |= {p.id for p in self.points.values() if p.observed}
        unread = [p for p in self.points if p not in read]
        if unread:
            self.warnings.append(f"{self.name}: points without observations, left out: {', '.join(unread)}")
        # No set, no vector and nothing in plan: a height network.
        heights = not self.stations and not self.coordinate_differences and all(
            set(p.fixed + p.adjusted + "".join(p.observed)) <= {"z"} for p in self.points.values() if p.id in read)
        axes = "z" if heights else "xyz" if self.three_d else "xy"
        points = []
        for p in self.points.values():
            if p.id not in read:
                continue
            points.append(self.point_row(p, axes))
        # Fixed coordinates, or observed ones (weighted control), hold it.
        fixed = any(p.fixed or p.observed for p in self.points.values() if p.id in read)
        if not fixed and not any(p.constrained for p in self.points.values()):
            self.problems.append(Problem("no fixed coordinates (fix), no observed ones (<coordinates>) and no "
                                         "constrained ones (adj in capitals): nothing holds the network",
                                         file=self.name))
        settings = {"datum": "control" if fixed else "free", "earth_model": "flat",
                    "dimension": {"z": "1d", "xy": "2d"}.get(axes, "3d"),
                    "confidence": 0.95, "covariance": "a_posteriori"}
        settings.update(self.settings)
        doc: Dict[str, Any] = {
            "instruments": [{"id": INSTRUMENT, "kind": "total_station", "hz_direction": self.sense,
                             "coverage_k": 1, "station_centring_mm": CENTRING_MM}],
            "stations": self.stations, "points": points, "observations": self.observations}
        if self.height_differences:
            doc["height_differences"] = self.height_differences
        if self.coordinate_differences:
            doc["coordinate_differences"] = self.coordinate_differences
        if self.angles:
            doc["angles"] = self.angles
        if self.control_covariances:
            doc["control_covariances"] = self.control_covariances
        doc["settings"] = settings
        return doc

    def point_row(self, p: _Point, axes: str) -> Dict[str, Any]:
        """A points row: control where fixed or observed, marker otherwise."""
        gx, gy, gz = p.xyz
        row: Dict[str, Any] = {"id": p.id, "role": "control" if p.fixed or p.observed else "marker"}
        known: Dict[str, float] = {}
        if gx is not None and gy is not None:
            x, y = self.plan(gx, gy)
            known.update(x=x * 1000.0, y=y * 1000.0)
        if gz is not None:
            known["z"] = gz * 1000.0
        elif axes == "xy" and known:
            known["z"] = 0.0
        fixed = self.metronet_axes(p.fixed.replace("z", "") if axes == "xy" else p.fixed)
        for k in axes:
            held, observed = k in fixed, k in p.observed
            if held and observed:
                self.problems.append(Problem(f"point {p.id}: {k} both fixed and observed", file=self.name,
                                             row=p.line, row_label="line"))
            if held:
                row[f"sigma_{k}_mm"] = 0.0
            elif observed:
                known[k] = p.observed[k]
                row[f"sigma_{k}_mm"] = math.sqrt(p.covariance[(k, k)])
        if set(p.observed) == set("xyz"):
            row.update(sigma_xy_mm2=p.covariance[("x", "y")], sigma_xz_mm2=p.covariance[("x", "z")],
                       sigma_yz_mm2=p.covariance[("y", "z")])
        elif len(p.observed) > 1 and any(p.covariance[(a, b)] for a in p.observed for b in p.observed if a != b):
            self.problems.append(Problem(f"point {p.id}: covariances between two of its coordinates are read "
                                         "with all three", file=self.name, row=p.line, row_label="line"))
        free = set(self.metronet_axes(p.adjusted)) | set(fixed) | set(p.observed)
        missing = [k for k in axes if k not in free]
        if missing:
            self.problems.append(Problem(f"point {p.id}: {', '.join(missing)} neither fixed nor adjusted (fix, adj)",
                                         file=self.name, row=p.line, row_label="line"))
        if p.constrained:
            row["datum"] = True
        if set(known) == set("xyz"):
            row.update(x_mm=known["x"], y_mm=known["y"], z_mm=known["z"])
        else:
            for k in fixed + "".join(p.observed):
                if k in known:
                    row[f"{k}_mm"] = known[k]
        return row


def read(path: Path) -> Tuple[Dict[str, Any], List[str]]:
    """The network document a gama-local input file describes, and the
    warnings met reading it; InputError with every problem, located by line."""
    name = str(path)
    text = Path(path).read_text(encoding="utf-8")
    r = _Document(name, parse(text, name))
    doc = r.document()
    if r.problems:
        raise InputError(f"{name}: {len(r.problems)} problem(s) in the gama-local document", r.problems)
    return doc, r.warnings
