"""The tables and settings of metronet's documents (docs/datamodel.md). The
network document's tables and every document's settings are the core's own
declarations (`_core.network_tables`, `_core.settings_specs`), so their
names, kinds, choices, ranges and defaults are stated once, in the core; the
tables of the transformation and laser-target documents, which only the
Python layer reads, are declared here. The readers, the validation, the
Excel templates, the command line and the docs all derive from these."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Tuple

from .. import _core


@dataclass(frozen=True)
class Range:
    """The values a number may take; an open end excludes its bound."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = True
    high_open: bool = True

    def words(self) -> str:
        """The range in words ("greater than 0"); empty when any number will do."""
        lo, hi = self.low, self.high
        if math.isinf(lo) and math.isinf(hi):
            return ""
        if math.isinf(hi):
            if lo == 0 and not self.low_open:
                return "not negative"
            return f"greater than {lo:g}" if self.low_open else f"at least {lo:g}"
        if math.isinf(lo):
            return f"less than {hi:g}" if self.high_open else f"at most {hi:g}"
        if self.low_open and self.high_open:
            return f"strictly between {lo:g} and {hi:g}"
        return f"between {lo:g} and {hi:g}"

    def refuses(self, x: float) -> Optional[str]:
        """Why `x` is out of the range, or None."""
        return f"must be {self.words()}" if self.outside(x) else None

    def outside(self, x):
        """Whether `x` (a number or an array of them) is out of the range."""
        below = x <= self.low if self.low_open else x < self.low
        above = x >= self.high if self.high_open else x > self.high
        return below | above


ANY = Range()
POSITIVE = Range(0.0)
NONNEGATIVE = Range(0.0, low_open=False)


@dataclass(frozen=True)
class Column:
    name: str
    #: "text", "number", "int", "bool" or "choice"
    kind: str
    required: bool = False
    help: str = ""
    choices: Tuple[str, ...] = ()
    range: Range = ANY
    #: whether a template's sheet has the column (the instructions list every one)
    template: bool = True


@dataclass(frozen=True)
class Table:
    name: str
    columns: Tuple[Column, ...]
    help: str = ""
    required: bool = True
    #: the column whose values must be unique, if any
    key: Optional[str] = "id"
    #: settings (key, value) under which a required table may be empty or absent
    optional_when: Tuple[Tuple[str, str], ...] = ()

    def column(self, name: str) -> Column:
        return next(c for c in self.columns if c.name == name)


@dataclass(frozen=True)
class Setting:
    key: str
    kind: str
    default: object
    help: str = ""
    choices: Tuple[str, ...] = ()
    range: Range = ANY


@dataclass(frozen=True)
class DocumentSchema:
    kind: str
    tables: Tuple[Table, ...]
    settings: Tuple[Setting, ...] = field(default_factory=tuple)
    #: text of the note on units and conventions shown in templates
    note: str = ""

    def table(self, name: str) -> Table:
        return next(t for t in self.tables if t.name == name)

    def setting(self, key: str) -> Setting:
        return next(s for s in self.settings if s.key == key)


def _range(r: dict) -> Range:
    return Range(r["low"], r["high"], r["low_open"], r["high_open"])


def _settings(kind: str) -> Tuple[Setting, ...]:
    return tuple(Setting(s["key"], s["kind"], s["default"], s["help"], tuple(s["choices"]), _range(s["range"]))
                 for s in _core.settings_specs(kind))


#: The network's tables of stations and their readings, which a height
#: network (levelling: `dimension = 1d`) does without.
STATION_TABLES = ("instruments", "stations", "observations")


def _core_tables() -> Tuple[Table, ...]:
    return tuple(
        Table(t["name"], tuple(Column(c["name"], c["kind"], c["required"], c["help"], tuple(c["choices"]),
                                      _range(c["range"])) for c in t["columns"]),
              t["help"], t["required"], t["key"],
              (("dimension", "1d"),) if t["name"] in STATION_TABLES else ())
        for t in _core.network_tables())


def _point_columns(with_sigma: bool) -> Tuple[Column, ...]:
    cols = [
        Column("id", "text", True, "point name, matched between the tables"),
        Column("x_mm", "number", True, "x coordinate, mm"),
        Column("y_mm", "number", True, "y coordinate, mm"),
        Column("z_mm", "number", True, "z coordinate, mm"),
    ]
    if with_sigma:
        cols += [
            Column(f"s_{a}_mm", "number", False, f"standard deviation of one reading of {a}, mm", range=POSITIVE)
            for a in "xyz"
        ]
        cols.append(Column("n", "int", False, "readings averaged (sigma of the mean = s / sqrt(n)); default 1",
                           range=POSITIVE))
        # A network's results as they come (their Points sheet or JSON):
        # the coordinates' standard deviations and covariances.
        cols += [Column(f"s{a}_mm", "number", False, f"standard deviation of the coordinate {a}, mm, as network "
                        "results give it (instead of s_*_mm and n)", range=POSITIVE, template=False) for a in "xyz"]
        cols += [Column(f"s{a}_mm2", "number", False, f"covariance of the coordinates {a[0]} and {a[1]}, mm^2, as "
                        "network results give it (with sx_mm, sy_mm, sz_mm)", template=False)
                 for a in ("xy", "xz", "yz")]
    return tuple(cols)


def _number(name: str, help: str, required: bool = False, range: Range = ANY) -> Column:
    return Column(name, "number", required, help, range=range)


TRANSFORM = DocumentSchema(
    kind="transform",
    tables=(
        Table("source", _point_columns(True), "common points measured in the source frame"),
        Table("target", _point_columns(True), "the same points measured in the target frame"),
        Table("apply", _point_columns(True), "further source-frame points to carry into the target frame",
              required=False),
    ),
    settings=_settings("transform"),
    note=(
        "Units: millimetres. Model: target = S * source + T (S = s R for similarity, R for rigid, general "
        "3x3 for affine). Standard deviations are one sigma; a table without s_*_mm columns gets sigma = 1 mm. "
        "Points are matched by id. Residual = measured minus adjusted."
    ),
)

NETWORK = DocumentSchema(
    kind="network",
    tables=_core_tables(),
    settings=_settings("network"),
    note=(
        "Units: millimetres; angles in degrees (_deg) or arc seconds (_arcsec). Frames right-handed, global +Z up. "
        "Spherical readings: x = sd sin(v) cos(hz), y = sd sin(v) sin(hz), z = sd cos(v). A station's pose maps "
        "instrument to global: X = s R x + t. Instrument figures are expanded uncertainties U (sigma = U / k)."
    ),
)

POSE = DocumentSchema(
    kind="pose",
    tables=(
        Table("calibration", (
            _number("x_px", "spot centre x, pixels", True),
            _number("y_px", "spot centre y, pixels", True),
            _number("mu_deg", "incident beam azimuth in the camera frame, degrees", True),
            _number("nu_deg", "incident beam elevation in the camera frame, degrees", True),
        ), "the camera's look-up table (a regular grid or scattered points)", required=False, key=None),
        Table("readings", (
            Column("id", "text", True, "reading name"),
            _number("theta_deg", "the instrument's horizontal angle to the target (ccw from its +x), degrees", True),
            _number("incl_x_deg", "inclinometer x reading (gamma'), degrees", True),
            _number("incl_y_deg", "inclinometer y reading (beta'), degrees", True),
            _number("spot_x_px", "spot centre x, pixels (or give mu_deg, nu_deg, or image)"),
            _number("spot_y_px", "spot centre y, pixels"),
            _number("mu_deg", "beam azimuth in the camera frame, degrees (instead of the spot)"),
            _number("nu_deg", "beam elevation in the camera frame, degrees"),
            Column("image", "text", False, "a camera frame file (.npy or an image), relative to the document"),
            *[_number(f"target_{a}_mm", f"the target's prism in the instrument frame, {a}, mm (calibration)")
              for a in "xyz"],
            *[_number(f"prism_{a}_mm", f"the reference prism in the instrument frame, {a}, mm (calibration)")
              for a in "xyz"],
        ), "one row per pose"),
    ),
    settings=_settings("pose"),
    note=("Angles in degrees (_deg) or arc seconds (_arcsec), positions in mm, spots in pixels. "
          "Attitude R = Rz(yaw) Rx(pitch) Ry(roll), target to instrument frame ([Yang2015] eq. 7)."),
)

VARIANTS = DocumentSchema(
    kind="variants",
    tables=(
        Table("variants", (
            Column("variant", "text", True, "the candidate layout's name"),
            Column("station", "text", True, "a station of the planned network this layout sets up"),
            *[_number(f"{a}_mm", f"the station's position in this layout, {a}, mm (empty: the network's)")
              for a in "xyz"],
            _number("heading_deg", "the station's heading in this layout, degrees (empty: the network's)"),
        ), "one row per layout and station it sets up", key=None),
    ),
    note=("Each layout is the planned network with only its stations (the observations planned from the "
          "others left out), each where the row puts it. Units: millimetres, degrees."),
)

DOCUMENTS = {TRANSFORM.kind: TRANSFORM, NETWORK.kind: NETWORK, POSE.kind: POSE, VARIANTS.kind: VARIANTS}

#: The unit a column's name ends in (its suffix), for the core's tables.
UNIT_SUFFIXES = ("mm", "mm2", "deg", "arcsec", "ppm", "px")


def unit_of(name: str) -> str:
    """The unit a column name states (`x_mm` -> mm), or "" for a pure number."""
    suffix = name.rsplit("_", 1)[-1]
    return suffix if "_" in name and suffix in UNIT_SUFFIXES else ""
