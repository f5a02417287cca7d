//! The network as the core solves it: instruments, stations, points,
//! observations and scale bars, indexed by position, in the core's units
//! (mm, radians, one-sigma values, hz counter-clockwise), with the ids they
//! came with. [`super::input`] builds it from a document's tables; the
//! conventions are in [`crate::conventions`].

use crate::choice;
use crate::InputProblem;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

choice! {
    /// What kind of instrument a station is.
    pub enum InstrumentKind: "instrument kind" {
        LaserTracker = "laser_tracker",
        TotalStation = "total_station",
        /// An instrument that reports Cartesian points.
        Generic = "generic",
    }
}

choice! {
    /// Which way an instrument's horizontal circle counts.
    pub enum HzDirection: "hz_direction" {
        /// Counter-clockwise from the instrument's +x axis (the core's sense).
        Ccw = "ccw",
        /// Clockwise (surveying habit): hz -> -hz at the edge.
        Cw = "cw",
    }
}

choice! {
    /// What a point is in the survey.
    pub enum Role: "point role" {
        Marker = "marker",
        Temporary = "temporary",
        ScaleBar = "scalebar",
        Control = "control",
    }
}

choice! {
    /// What a scale bar's calibrated length does.
    pub enum BarUse: "scale bar use" {
        /// It joins the adjustment.
        Constraint = "constraint",
        /// It is only compared with the adjusted points.
        Check = "check",
    }
}

/// An instrument's uncertainty model, as one-sigma values (the specified U
/// divided by the coverage factor k, angles in radians).
#[derive(Clone, Debug)]
pub struct Instrument {
    pub kind: InstrumentKind,
    /// `sigma_sd = distance_a_mm + distance_b_ppm 1e-6 sd`
    pub distance_a_mm: f64,
    pub distance_b_ppm: f64,
    /// sigma of hz
    pub sigma_hz_rad: f64,
    /// sigma of v (the zenith angle)
    pub sigma_v_rad: f64,
    /// Isotropic point model for Cartesian readings:
    /// `sigma = point_a_mm + point_b_ppm 1e-6 D` per axis.
    pub point_a_mm: f64,
    pub point_b_ppm: f64,
    /// Centring of the targets the instrument sights (an SMR in its nest,
    /// a prism over its mark): one sigma per axis, isotropic, mm; part of
    /// the instrument model (`rows.rs`).
    pub target_centring_mm: f64,
    /// Centring of the instrument over the mark of a station set up over a
    /// point: one sigma per axis, isotropic, mm (`rows.rs`).
    pub station_centring_mm: f64,
}

#[derive(Clone, Debug)]
pub struct Station {
    pub instrument: usize,
    /// The instrument's z axis is the local vertical: 4 unknowns
    /// (position and azimuth) instead of 6.
    pub levelled: bool,
    /// One more unknown: the station's scale `s` of `X = s R x + t`.
    pub free_scale: bool,
    /// Set up over a point: the instrument's centre is that point raised by
    /// the instrument height along the local vertical, to within the
    /// instrument's `station_centring_mm`.
    pub over: Option<SetUpOver>,
    /// The ids of the station's direction sets (the `set` column): the
    /// first ("" for the readings given none) is the station's orientation,
    /// each later one turns the horizontal circle by an unknown offset of
    /// its own ([`Observation::set`]).
    pub sets: Vec<String>,
    /// Whether the instrument's horizontal circle counts clockwise (read
    /// as `hz -> -hz`): the sense the sets' offsets are reported in.
    pub clockwise: bool,
    /// Whether a reading sees its orientation: false for a levelled station
    /// with no direction (hz) and no Cartesian reading (distances and
    /// zenith angles alone, as gama-local's sets without directions):
    /// its orientation is then held where the initial values put it
    /// (`RowKind::Orientation`) and reported as none.
    pub oriented: bool,
}

/// The mark a station is set up over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SetUpOver {
    pub point: usize,
    /// The instrument's centre above the mark, mm.
    pub height_mm: f64,
}

#[derive(Clone, Debug)]
pub struct Point {
    pub role: Role,
    /// Approximate coordinates (or known ones for control), when all three are given.
    pub approx: Option<Vector3<f64>>,
    /// Control points, per axis x, y, z: the known coordinate and its
    /// standard deviation (0 = held); None where the axis is not
    /// controlled (a point known in plan only, or in height only).
    pub control: [Option<Known>; 3],
    /// A control point known with a full 3x3 covariance C (its sigmas and
    /// the covariances between its axes): W = L^-1, C = L L^T (Cholesky),
    /// which whitens its three control rows (W (v - X): sigma 1 each).
    pub control_whitening: Option<Matrix3<f64>>,
    /// A datum point (GNU Gama's constrained coordinates): the inner
    /// constraints of a free datum, or of the motions the control leaves
    /// free, are over these points and keep them near their given
    /// coordinates (`datum.rs`).
    pub datum: bool,
}

/// A known coordinate of a control point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Known {
    pub value_mm: f64,
    pub sigma_mm: f64,
}

impl Known {
    /// All three coordinates of `x` known with `sigma_mm`.
    pub fn all(x: &Vector3<f64>, sigma_mm: f64) -> [Option<Known>; 3] {
        [0, 1, 2].map(|k| {
            Some(Known {
                value_mm: x[k],
                sigma_mm,
            })
        })
    }
}

impl Station {
    /// How many set offsets the station has: one per set after its first.
    pub fn offsets(&self) -> usize {
        self.sets.len().saturating_sub(1)
    }
}

impl Point {
    /// Whether the point controls axis `k` (0 x, 1 y, 2 z).
    pub fn controls(&self, k: usize) -> bool {
        self.control[k].is_some()
    }
}

/// One reading of a station to a point: the mean of `n` repeats.
#[derive(Clone, Debug)]
pub enum Reading {
    /// Any subset of horizontal angle, zenith angle and slope distance.
    Spherical {
        hz_rad: Option<f64>,
        v_rad: Option<f64>,
        sd_mm: Option<f64>,
        /// A horizontal distance instead of the slope distance.
        hd_mm: Option<f64>,
        /// An azimuth instead of hz (a gyro-theodolite's, a GNSS pair's):
        /// the line's direction about the local vertical, clockwise from
        /// grid north (+Y), rad; it does not turn with the station's
        /// orientation (levelled stations).
        az_rad: Option<f64>,
        /// Sample standard deviations of the repeats (Type A) of hz, v, sd.
        s_hz_rad: Option<f64>,
        s_v_rad: Option<f64>,
        s_sd_mm: Option<f64>,
    },
    /// A point in the instrument frame.
    Cartesian {
        xyz_mm: Vector3<f64>,
        s_xyz_mm: Option<Vector3<f64>>,
    },
}

#[derive(Clone, Debug)]
pub struct Observation {
    pub station: usize,
    pub point: usize,
    pub reading: Reading,
    /// Number of repeats averaged.
    pub n: u32,
    /// Standard deviations stated for this observation, per component in
    /// the reading's order (hz, v, sd in rad, rad, mm; or x, y, z in mm;
    /// [`super::model::Component::slot`]): the whole standard deviation of
    /// that component of the mean, in place of the weighting rule's.
    pub sigma: [Option<f64>; 3],
    /// The target's centre above the point, along the local vertical, mm.
    pub target_height_mm: f64,
    /// The station's direction set the reading is of, `Station::sets[set]`:
    /// 0 its first (the station's orientation); a later one's circle is
    /// turned by its offset `delta`: `hz = hz(pose) - delta`.
    pub set: usize,
}

#[derive(Clone, Debug)]
pub struct ScaleBar {
    pub point_a: usize,
    pub point_b: usize,
    pub length_mm: f64,
    pub sigma_mm: f64,
    pub use_: BarUse,
}

/// A height difference between two points (levelling): the height of
/// `to` less that of `from`, heights along the local vertical (above the
/// sphere through the origin, or z in the flat model).
#[derive(Clone, Debug)]
pub struct HeightDifference {
    pub from: usize,
    pub to: usize,
    pub dh_mm: f64,
    pub sigma_mm: f64,
}

/// Control points known together: covariances between their coordinates
/// (table `control_covariances`), up to [`GROUP_POINTS`] of them. Their
/// 3m known coordinates (x, y, z of each point in turn) and W = L^-1 of
/// their 3m x 3m covariance C = L L^T, which whitens their 3m control rows.
#[derive(Clone, Debug)]
pub struct ControlGroup {
    pub points: Vec<usize>,
    /// The rows of `control_covariances` that join it.
    pub rows: Vec<usize>,
    pub values_mm: DVector<f64>,
    pub covariance: DMatrix<f64>,
    pub whitening: DMatrix<f64>,
}

/// Most points a control group joins (its rows are one block of the solver).
pub const GROUP_POINTS: usize = 4;

/// A horizontal angle read at a station from one target to another (a
/// theodolite's angle between two directions): `hz(to) - hz(from)` in
/// the core's sense (counter-clockwise), which no orientation or set of
/// the station sees.
#[derive(Clone, Debug)]
pub struct Angle {
    pub station: usize,
    pub from: usize,
    pub to: usize,
    pub angle_rad: f64,
    /// Its standard deviation, rad.
    pub sigma_rad: f64,
}

/// A coordinate difference between two points, `to` less `from` in the
/// global frame (a GNSS baseline, a tie between two trackers), with its
/// 3x3 covariance C: W = L^-1 (C = L L^T) whitens its three rows.
#[derive(Clone, Debug)]
pub struct CoordinateDifference {
    pub from: usize,
    pub to: usize,
    pub d_mm: Vector3<f64>,
    pub whitening: Matrix3<f64>,
}

/// A planned set-up (pre-analysis): where the instrument stands and which
/// way its x axis points (the azimuth about the local vertical).
#[derive(Clone, Copy, Debug)]
pub struct SetUp {
    /// Where the instrument stands; `None` for a station set up over a
    /// point (it stands at that point, raised by its height).
    pub position_mm: Option<Vector3<f64>>,
    pub heading_rad: f64,
}

/// The earth model (docs/datamodel.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EarthModel {
    /// Every levelled station's z axis is the global +Z.
    Flat,
    /// A levelled station's z axis is the normal of a sphere of this radius
    /// through the origin, centre (0, 0, -R); zenith angles of levelled
    /// stations carry refraction.
    Sphere { radius_mm: f64, refraction_k: f64 },
}

impl EarthModel {
    pub fn centre(&self) -> Option<Vector3<f64>> {
        match self {
            EarthModel::Flat => None,
            EarthModel::Sphere { radius_mm, .. } => Some(Vector3::new(0.0, 0.0, -radius_mm)),
        }
    }

    /// The refraction of a zenith angle `v_rad` read over the slope
    /// distance `sd_mm` by a levelled station: `k d / (2R)`, `d = sd sin v`
    /// (docs/datamodel.md), so that `v_observed = v_geometric - refraction`;
    /// 0 in the flat model.
    pub fn refraction_rad(&self, sd_mm: f64, v_rad: f64) -> f64 {
        match self {
            EarthModel::Flat => 0.0,
            EarthModel::Sphere {
                radius_mm,
                refraction_k,
            } => refraction_k * sd_mm * v_rad.sin() / (2.0 * radius_mm),
        }
    }

    /// The height of `x` above the sphere through the origin, `|X - c| - R`,
    /// as `(|X - c|^2 - R^2) / (|X - c| + R)`: without the cancellation of
    /// two lengths of some 6e9 mm (whose difference would come in steps of
    /// 1e-6 mm).
    pub fn height_mm(&self, x: &Vector3<f64>) -> Option<f64> {
        match self {
            EarthModel::Flat => None,
            EarthModel::Sphere { radius_mm, .. } => {
                let r = *radius_mm;
                let excess = x.norm_squared() + 2.0 * x.z * r;
                Some(excess / ((x - self.centre()?).norm() + r))
            }
        }
    }
}

/// A network ready to adjust, with the ids of its tables for messages and
/// results; built by [`super::input::NetworkInput::validate`].
#[derive(Clone, Debug, Default)]
pub struct Network {
    pub instruments: Vec<Instrument>,
    pub stations: Vec<Station>,
    pub points: Vec<Point>,
    pub observations: Vec<Observation>,
    pub scale_bars: Vec<ScaleBar>,
    pub height_differences: Vec<HeightDifference>,
    pub coordinate_differences: Vec<CoordinateDifference>,
    pub angles: Vec<Angle>,
    pub control_groups: Vec<ControlGroup>,
    pub instrument_names: Vec<String>,
    pub station_names: Vec<String>,
    pub point_names: Vec<String>,
    pub bar_names: Vec<String>,
    /// Planned set-ups of the stations (pre-analysis), when every station has one.
    pub setups: Option<Vec<SetUp>>,
    /// Whether the observations are planned, not measured (pre-analysis).
    pub planned: bool,
    /// What was read but looks suspicious, located.
    pub warnings: Vec<InputProblem>,
    /// How many readings were taken in face II (zenith angle beyond 180
    /// deg) and reduced to face I when read: `hz + 180`, `v -> 360 - v`.
    pub face_two: usize,
}

impl Network {
    /// The points flagged `datum`.
    pub fn flagged_datum_points(&self) -> Vec<usize> {
        (0..self.points.len())
            .filter(|p| self.points[*p].datum)
            .collect()
    }

    /// The markers (or every point, if none is a marker).
    pub fn datum_points(&self) -> Vec<usize> {
        let markers: Vec<usize> = (0..self.points.len())
            .filter(|p| self.points[*p].role == Role::Marker)
            .collect();
        if markers.is_empty() {
            (0..self.points.len()).collect()
        } else {
            markers
        }
    }

    /// The ids of a row's station and point.
    pub fn names_of(&self, obs: usize) -> (&str, &str) {
        let o = &self.observations[obs];
        (&self.station_names[o.station], &self.point_names[o.point])
    }
}
