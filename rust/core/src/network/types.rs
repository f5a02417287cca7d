//! The network as the core sees it: instruments, stations, points,
//! observations and scale bars, indexed by position (the adapters map ids).
//! Units and senses: [`crate::conventions`] (mm, radians, hz counter-clockwise;
//! a clockwise instrument is converted at the edge).

use nalgebra::Vector3;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InstrumentKind {
    LaserTracker,
    TotalStation,
    Generic,
}

/// An instrument's uncertainty model, already as one-sigma values (the
/// adapters divide the specified U by the coverage factor k).
#[derive(Clone, Debug)]
pub struct Instrument {
    pub kind: InstrumentKind,
    /// `sigma_sd = distance_a_mm + distance_b_ppm 1e-6 sd`
    pub distance_a_mm: f64,
    pub distance_b_ppm: f64,
    /// sigma of hz and of v
    pub angle_rad: f64,
    /// Isotropic point model for Cartesian readings:
    /// `sigma = point_a_mm + point_b_ppm 1e-6 D` per axis.
    pub point_a_mm: f64,
    pub point_b_ppm: f64,
}

#[derive(Clone, Debug)]
pub struct Station {
    pub instrument: usize,
    /// The instrument's z axis is the local vertical: 4 unknowns
    /// (position and azimuth) instead of 6.
    pub levelled: bool,
    /// One more unknown: the station's scale `s` of `X = s R x + t`.
    pub free_scale: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Marker,
    Temporary,
    ScaleBar,
    Control,
}

#[derive(Clone, Debug)]
pub struct Point {
    pub role: Role,
    /// Approximate coordinates (or known ones for control).
    pub approx: Option<Vector3<f64>>,
    /// Control points: standard deviation of the known coordinates; 0 = fixed.
    pub control_sigma_mm: Option<f64>,
}

/// One reading of a station to a point: the mean of `n` repeats.
#[derive(Clone, Debug)]
pub enum Reading {
    /// Any subset of horizontal angle, zenith angle and slope distance.
    Spherical {
        hz_rad: Option<f64>,
        v_rad: Option<f64>,
        sd_mm: Option<f64>,
        /// Sample standard deviations of the repeats (Type A), same order.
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
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BarUse {
    /// The calibrated length joins the adjustment.
    Constraint,
    /// The length is only compared with the adjusted points.
    Check,
}

#[derive(Clone, Debug)]
pub struct ScaleBar {
    pub point_a: usize,
    pub point_b: usize,
    pub length_mm: f64,
    pub sigma_mm: f64,
    pub use_: BarUse,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Datum {
    /// Origin at `first`, +X towards `last` in plan, +Z up (levelled stations).
    Track { first: usize, last: usize },
    /// The control points (fixed or weighted).
    Control,
    /// Inner constraints over all markers (minimum trace).
    Free,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Weighting {
    Instrument,
    TypeA,
    Combined,
    Lagrange,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EarthModel {
    /// Every levelled station's z axis is the global +Z.
    Flat,
    /// A levelled station's z axis is the normal of a sphere of this radius
    /// through the origin, centre (0, 0, -R); zenith angles of levelled
    /// stations carry refraction `k d / (2R)`.
    Sphere { radius_mm: f64, refraction_k: f64 },
}

impl EarthModel {
    pub fn centre(&self) -> Option<Vector3<f64>> {
        match self {
            EarthModel::Flat => None,
            EarthModel::Sphere { radius_mm, .. } => Some(Vector3::new(0.0, 0.0, -radius_mm)),
        }
    }
}

#[derive(Clone, Debug)]
pub struct Settings {
    pub datum: Datum,
    pub weighting: Weighting,
    pub earth: EarthModel,
    pub max_iterations: usize,
    /// Relative decrease of the cost, and largest step relative to the
    /// network's size, below which the solver stops.
    pub tolerance: f64,
    pub confidence: f64,
    /// Data snooping (Baarda's iterative w-test), if any.
    pub snooping: Option<Snooping>,
    /// Power of the w-test for the minimal detectable biases (e.g. 0.80).
    pub power: f64,
    /// Monte Carlo point covariances, if any.
    pub monte_carlo: Option<MonteCarlo>,
    /// Robust estimation instead of plain least squares, if any.
    pub robust: Option<Robust>,
    /// Covariances a priori (sigma0 = 1: the stated uncertainties taken as
    /// right) instead of a posteriori (sigma0^2 Q).
    pub a_priori: bool,
}

/// The weight functions of robust estimation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RobustKind {
    /// Huber (1981): f(u) = 1 for |u| <= k, k / |u| beyond.
    Huber,
    /// The Danish method (Krarup, Juhl and Kubik 1980), in its continuous
    /// form: f(u) = 1 for |u| <= k, exp(1 - (u / k)^2) beyond.
    Danish,
}

/// Robust estimation by iteratively reweighted least squares: after each
/// adjustment every observation's weight is multiplied by f(u), u its
/// normalised residual v / (sigma sqrt(r)) with its stated sigma and its
/// redundancy number r in the least-squares adjustment, and the network
/// adjusted again, until no factor changes by more than 0.001 or
/// `max_rounds` adjustments. Observations with r < 0.1 keep their weight
/// (taking weight from what little else checks lets its point drift), and
/// the Danish method starts from Huber's weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Robust {
    pub kind: RobustKind,
    pub k: f64,
    pub max_rounds: usize,
}

impl Robust {
    pub fn factor(&self, u: f64) -> f64 {
        let a = u.abs();
        if a <= self.k {
            return 1.0;
        }
        match self.kind {
            RobustKind::Huber => self.k / a,
            RobustKind::Danish => (1.0 - (a / self.k).powi(2)).exp(),
        }
    }
}

/// Monte Carlo uncertainty: the adjusted observations perturbed with noise
/// from their standard deviations, the network adjusted again from the
/// solution, `samples` times, in parallel over the cores.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MonteCarlo {
    pub samples: usize,
    pub seed: u64,
}

impl Settings {
    /// Baarda's non-centrality delta0 = z(1 - alpha/2) + z(power), with alpha
    /// the snooping significance (0.001 without snooping): 4.13 for 0.001 and
    /// 0.80.
    pub fn reliability_delta0(&self) -> f64 {
        use statrs::distribution::{ContinuousCDF, Normal};
        let n = Normal::new(0.0, 1.0).expect("standard normal");
        let alpha = self.snooping.map_or(0.001, |s| s.significance);
        n.inverse_cdf(1.0 - alpha / 2.0) + n.inverse_cdf(self.power)
    }
}

/// Baarda's data snooping: after each adjustment the observation with the
/// largest normalised residual |w| is rejected if |w| exceeds the two-sided
/// critical value of the standard normal distribution at `significance`,
/// and the network is adjusted again, one observation at a time. Only
/// observations that something checks are tested (redundancy r >= 0.001,
/// those with a minimal detectable bias).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Snooping {
    /// Significance of each test (alpha_0), e.g. 0.001: critical |w| = 3.29.
    pub significance: f64,
    pub max_rejections: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            datum: Datum::Free,
            weighting: Weighting::Instrument,
            earth: EarthModel::Sphere {
                radius_mm: 6_371_000_000.0,
                refraction_k: 0.13,
            },
            max_iterations: 50,
            tolerance: 1e-10,
            confidence: 0.95,
            snooping: None,
            power: 0.80,
            monte_carlo: None,
            robust: None,
            a_priori: false,
        }
    }
}

/// A network ready to adjust; the adapters build it and name its ids.
#[derive(Clone, Debug, Default)]
pub struct Network {
    pub instruments: Vec<Instrument>,
    pub stations: Vec<Station>,
    pub points: Vec<Point>,
    pub observations: Vec<Observation>,
    pub scale_bars: Vec<ScaleBar>,
    /// Names for messages: `station_names[i]`, `point_names[j]`.
    pub station_names: Vec<String>,
    pub point_names: Vec<String>,
}
