"""The tables of metronet's documents (DATAMODEL.md), declared once. The
readers, the validation, the Excel templates and the docs all derive from
these declarations."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Tuple


@dataclass(frozen=True)
class Column:
    name: str
    #: "text", "number", "int", "bool" or "choice"
    kind: str
    required: bool = False
    help: str = ""
    choices: Tuple[str, ...] = ()
    #: numbers must be > 0 (standard deviations, counts)
    positive: bool = False
    #: numbers must be >= 0
    nonnegative: bool = False


@dataclass(frozen=True)
class Table:
    name: str
    columns: Tuple[Column, ...]
    help: str = ""
    required: bool = True
    #: the column whose values must be unique, if any
    key: Optional[str] = "id"

    def column(self, name: str) -> Column:
        return next(c for c in self.columns if c.name == name)


@dataclass(frozen=True)
class Setting:
    key: str
    kind: str
    default: object
    help: str = ""
    choices: Tuple[str, ...] = ()


@dataclass(frozen=True)
class DocumentSchema:
    kind: str
    tables: Tuple[Table, ...]
    settings: Tuple[Setting, ...] = field(default_factory=tuple)
    #: text of the note on units and conventions shown in templates
    note: str = ""

    def table(self, name: str) -> Table:
        return next(t for t in self.tables if t.name == name)


def _point_columns(with_sigma: bool) -> Tuple[Column, ...]:
    cols = [
        Column("id", "text", True, "point name, matched between the tables"),
        Column("x_mm", "number", True, "x coordinate, mm"),
        Column("y_mm", "number", True, "y coordinate, mm"),
        Column("z_mm", "number", True, "z coordinate, mm"),
    ]
    if with_sigma:
        cols += [
            Column(f"s_{a}_mm", "number", False, f"standard deviation of one reading of {a}, mm", positive=True)
            for a in "xyz"
        ]
        cols.append(Column("n", "int", False, "readings averaged (sigma of the mean = s / sqrt(n)); default 1",
                           positive=True))
    return tuple(cols)


TRANSFORM = DocumentSchema(
    kind="transform",
    tables=(
        Table("source", _point_columns(True), "common points measured in the source frame"),
        Table("target", _point_columns(True), "the same points measured in the target frame"),
        Table("apply", _point_columns(True), "further source-frame points to carry into the target frame",
              required=False),
    ),
    settings=(
        Setting("model", "choice", "similarity", "rigid (6), similarity (7) or affine (12 parameters)",
                ("rigid", "similarity", "affine")),
        Setting("method", "choice", "wtls",
                "ls: errors in target, unit weights; wls: errors in target, weighted; "
                "wtls: errors in both frames (errors-in-variables)", ("ls", "wls", "wtls")),
        Setting("max_iterations", "int", 100, "solver iteration limit"),
        Setting("tolerance", "number", 1e-12, "largest dimensionless parameter step at convergence"),
        Setting("snooping", "bool", False, "data snooping: remove the common point that does not fit, one at a time"),
        Setting("significance", "number", 0.001, "significance of each point's test"),
        Setting("max_rejections", "int", 3, "most common points data snooping may remove"),
    ),
    note=(
        "Units: millimetres. Model: target = S * source + T (S = s R for similarity, R for rigid, general "
        "3x3 for affine). Standard deviations are one sigma; a table without s_*_mm columns gets sigma = 1 mm. "
        "Points are matched by id. Residual = measured minus adjusted."
    ),
)

def _number(name: str, help: str, required: bool = False, **kw) -> Column:
    return Column(name, "number", required, help, **kw)


NETWORK = DocumentSchema(
    kind="network",
    tables=(
        Table("instruments", (
            Column("id", "text", True, "instrument name"),
            Column("kind", "choice", True, "laser_tracker, total_station or generic",
                   choices=("laser_tracker", "total_station", "generic")),
            _number("distance_a_mm", "range uncertainty U = a + b 1e-6 sd: a, mm", nonnegative=True),
            _number("distance_b_ppm", "range uncertainty: b, ppm", nonnegative=True),
            _number("angle_arcsec", "uncertainty U of hz and of v, arcsec", nonnegative=True),
            _number("point_a_mm", "point model U = a + b 1e-6 D for Cartesian readings: a, mm", nonnegative=True),
            _number("point_b_ppm", "point model: b, ppm", nonnegative=True),
            _number("coverage_k", "coverage factor of the U above; default 2", positive=True),
            Column("hz_direction", "choice", False, "ccw (default) or cw", choices=("ccw", "cw")),
        ), "instrument uncertainty models (expanded uncertainties U)"),
        Table("stations", (
            Column("id", "text", True, "station name"),
            Column("instrument", "text", True, "an instruments id"),
            Column("levelled", "bool", False, "true: z axis is the local vertical (4 unknowns); default false"),
            Column("free_scale", "bool", False, "true: one more unknown, the station's scale; default false"),
            _number("x_mm", "planned position x, mm (metronet plan only)"),
            _number("y_mm", "planned position y, mm (metronet plan only)"),
            _number("z_mm", "planned position z, mm (metronet plan only)"),
            _number("heading_deg", "planned azimuth of the instrument's x axis about the vertical, degrees "
                    "(metronet plan only; default 0)"),
        ), "instrument set-ups"),
        Table("points", (
            Column("id", "text", True, "point name"),
            Column("role", "choice", True, "marker, temporary, scalebar or control",
                   choices=("marker", "temporary", "scalebar", "control")),
            _number("x_mm", "approximate x (known, for control), mm"),
            _number("y_mm", "approximate y, mm"),
            _number("z_mm", "approximate z, mm"),
            _number("sigma_mm", "control points: standard deviation of the known coordinates (0 = fixed)",
                    nonnegative=True),
        ), "markers, temporary markers, scale-bar ends and control points"),
        Table("observations", (
            Column("station", "text", True, "a stations id"),
            Column("point", "text", True, "a points id"),
            _number("hz_deg", "horizontal angle, degrees (ccw from the instrument's x axis unless cw)"),
            _number("v_deg", "zenith angle, degrees"),
            _number("sd_mm", "slope distance, mm", positive=True),
            _number("x_mm", "Cartesian reading in the instrument frame, mm"),
            _number("y_mm", "Cartesian reading, mm"),
            _number("z_mm", "Cartesian reading, mm"),
            Column("n", "int", False, "number of repeats averaged; default 1", positive=True),
            _number("s_hz_arcsec", "sample standard deviation of the repeats (Type A)", nonnegative=True),
            _number("s_v_arcsec", "Type A, arcsec", nonnegative=True),
            _number("s_sd_mm", "Type A, mm", nonnegative=True),
            _number("s_x_mm", "Type A, mm", nonnegative=True),
            _number("s_y_mm", "Type A, mm", nonnegative=True),
            _number("s_z_mm", "Type A, mm", nonnegative=True),
        ), "one row per station and point: the mean of the repeats", key=None),
        Table("scale_bars", (
            Column("id", "text", True, "scale bar name"),
            Column("point_a", "text", True, "a points id"),
            Column("point_b", "text", True, "a points id"),
            _number("length_mm", "calibrated length, mm", True, positive=True),
            _number("sigma_mm", "standard deviation of the length, mm", True, positive=True),
            Column("use", "choice", False, "constraint or check (default)", choices=("constraint", "check")),
        ), "calibrated lengths", required=False),
    ),
    settings=(
        Setting("datum", "choice", "track", "track, control or free", ("track", "control", "free")),
        Setting("first_point", "text", None, "track datum origin; default the first marker"),
        Setting("last_point", "text", None, "track datum +X direction; default the last marker"),
        Setting("weighting", "choice", "instrument", "instrument, type_a, combined or lagrange",
                ("instrument", "type_a", "combined", "lagrange")),
        Setting("earth_model", "choice", "sphere", "sphere or flat", ("sphere", "flat")),
        Setting("earth_radius_m", "number", 6371000.0, "radius of the sphere, m"),
        Setting("refraction_k", "number", 0.13, "coefficient of refraction for levelled stations"),
        Setting("max_iterations", "int", 50, "solver iteration limit"),
        Setting("tolerance", "number", 1e-10, "largest step relative to the network's size at convergence"),
        Setting("confidence", "number", 0.95, "for ellipsoids and the global test"),
        Setting("snooping", "bool", False, "data snooping: reject blunders one at a time by Baarda's w-test"),
        Setting("significance", "number", 0.001, "significance of each w-test (0.001: critical |w| 3.29)"),
        Setting("max_rejections", "int", 10, "most observations data snooping may reject"),
        Setting("monte_carlo_samples", "int", 0, "Monte Carlo point uncertainties: samples (0: none)"),
        Setting("monte_carlo_seed", "int", 1, "seed of the Monte Carlo noise"),
        Setting("robust", "choice", "none", "robust estimation: none, huber or danish (reweighting; not with "
                "snooping)", ("none", "huber", "danish")),
        Setting("robust_k", "number", None, "robust threshold on the normalised residual (huber 2.0, danish 2.5)"),
        Setting("covariance", "choice", "a_posteriori", "a_posteriori (sigma0^2 Q) or a_priori (Q: the stated "
                "uncertainties taken as right)", ("a_posteriori", "a_priori")),
    ),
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
    settings=(
        Setting("delta_alpha_deg", "number", 0.0, "camera-to-target azimuth offset, degrees (when known)"),
        Setting("calibrate", "bool", False, "estimate delta_alpha (and the prism offset) from the prism readings"),
        Setting("s_delta_alpha_deg", "number", 0.0, "standard deviation of a known delta_alpha, degrees"),
        Setting("s_incl_deg", "number", 0.005, "inclinometer standard deviation, degrees (DA-A45: 0.005)"),
        Setting("s_spot_px", "number", 0.1, "spot-centre standard deviation, pixels"),
        Setting("s_mapping_deg", "number", 0.0, "calibration map standard deviation, degrees"),
        Setting("s_theta_arcsec", "number", 1.0, "instrument horizontal angle standard deviation, arcsec"),
        Setting("s_prism_mm", "number", 0.01, "prism coordinate standard deviation for the calibration, mm"),
        Setting("inclinometer_range_deg", "number", 15.0, "the inclinometer's range, degrees"),
    ),
    note=("Angles in degrees (_deg) or arc seconds (_arcsec), positions in mm, spots in pixels. "
          "Attitude R = Rz(yaw) Rx(pitch) Ry(roll), target to instrument frame ([Yang2015] eq. 7)."),
)

DOCUMENTS = {TRANSFORM.kind: TRANSFORM, NETWORK.kind: NETWORK, POSE.kind: POSE}
