//! What an adjustment gives: the adjusted points and stations with their
//! covariances, one result per scalar observation row, the scale bars, the
//! global test and the solver's report.

use super::model::Component;
use crate::snooping::Rejection;
use crate::solve::SolveReport;
pub use crate::statistics::GlobalTest;
use nalgebra::{DMatrix, Matrix3, Vector3};

/// What a scalar observation row measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RowKind {
    /// A component of observation `obs`.
    Reading { obs: usize, component: Component },
    /// The length of scale bar `bar` (constraint bars only).
    Bar { bar: usize },
    /// Coordinate `axis` of weighted control point `point`.
    Control { point: usize, axis: usize },
    /// Height difference `index` (table `height_differences`).
    HeightDifference { index: usize },
    /// Whitened row `axis` of coordinate difference `index` (table
    /// `coordinate_differences`).
    CoordinateDifference { index: usize, axis: usize },
    /// Station `station`'s centre less its mark raised by the instrument
    /// height, along global `axis`: 0 to within the centring.
    Centring { station: usize, axis: usize },
    /// Angle `index` (table `angles`).
    Angle { index: usize },
    /// The orientation of a levelled station that no reading orients
    /// (`Station::oriented`), held: `kappa`, value 0, sigma 1 rad; no other
    /// row sees it, so it is met exactly and changes nothing else.
    Orientation { station: usize },
    /// Whitened row `row` of control group `group` (table
    /// `control_covariances`): of coordinate `row % 3` of its point `row / 3`.
    ControlGroup { group: usize, row: usize },
}

/// The result of one scalar observation.
#[derive(Clone, Debug)]
pub struct RowResult {
    pub kind: RowKind,
    /// The value measured (zenith angles corrected for refraction), radians
    /// or mm; the adjusted value is `measured - residual`.
    pub measured: f64,
    /// Measured minus adjusted (radians for angles, mm for lengths).
    pub residual: f64,
    pub sigma: f64,
    /// Redundancy number r = 1 - (J Q J^T)_ii / sigma_i^2 (NaN without
    /// reliability).
    pub redundancy: f64,
    /// Normalised residual (Baarda's w), a priori: v / (sigma sqrt(r)).
    pub w: Option<f64>,
    /// Minimal detectable bias (internal reliability, Baarda 1968):
    /// delta0 sigma / sqrt(r), the smallest error the w-test finds with the
    /// chosen significance and power; `None` where nothing checks the
    /// observation (r < 0.001).
    pub mdb: Option<f64>,
    /// External reliability: how far a bias of the size of the MDB, left
    /// undetected, moves the point(s) the observation measures (mm, the
    /// largest); `None` with the MDB.
    pub mdb_effect_mm: Option<f64>,
    /// Robust estimation: the factor the final adjustment multiplied the
    /// row's weight by (1 without robust estimation); `w` is then the
    /// normalised residual with the stated sigma, `sigma` the stated one.
    pub weight_factor: f64,
}

#[derive(Clone, Debug)]
pub struct StationResult {
    pub t: Vector3<f64>,
    pub rotation: Matrix3<f64>,
    /// A levelled station's hz orientation, `kappa` of `model.rs`.
    pub kappa: Option<f64>,
    pub scale: f64,
    /// The offsets of its direction sets after the first, rad, in the
    /// core's sense (counter-clockwise).
    pub sets: Vec<f64>,
}

#[derive(Clone, Debug)]
pub struct BarResult {
    pub adjusted_mm: f64,
    /// Adjusted minus calibrated.
    pub error_mm: f64,
    /// Standard deviation of the adjusted length.
    pub sigma_mm: f64,
}

/// A confidence ellipsoid: semi-axes (largest first), sqrt of the
/// covariance's eigenvalues times sqrt(chi2_3(confidence)), and their
/// directions, the columns of `axes` (a right-handed rotation).
#[derive(Clone, Debug)]
pub struct Ellipsoid {
    pub semi_axes_mm: [f64; 3],
    pub axes: Matrix3<f64>,
}

impl Ellipsoid {
    /// None computed (covariance = none): NaN.
    pub fn none() -> Self {
        Ellipsoid {
            semi_axes_mm: [f64::NAN; 3],
            axes: Matrix3::repeat(f64::NAN),
        }
    }

    pub fn of(covariance: &Matrix3<f64>, k: f64) -> Self {
        let eig = covariance.symmetric_eigen();
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let semi = order.map(|j| k * eig.eigenvalues[j].max(0.0).sqrt());
        let mut axes =
            Matrix3::from_columns(&order.map(|j| eig.eigenvectors.column(j).into_owned()));
        if axes.determinant() < 0.0 {
            axes.set_column(2, &(-axes.column(2)));
        }
        Ellipsoid {
            semi_axes_mm: semi,
            axes,
        }
    }
}

/// What data snooping rejected of a network: a row, and its residual then.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RejectedRow {
    pub kind: RowKind,
    pub residual: f64,
}

#[derive(Clone, Debug)]
pub struct Adjustment {
    pub points: Vec<Vector3<f64>>,
    /// 3x3 covariance of every point (sigma0^2 Q, or Q a priori).
    pub point_covariance: Vec<Matrix3<f64>>,
    /// Every point's confidence ellipsoid at the confidence.
    pub point_ellipsoids: Vec<Ellipsoid>,
    /// Earth model `sphere`: every point's height above the sphere through
    /// the origin, `|X - c| - R`.
    pub heights: Option<Vec<f64>>,
    /// The covariance of every station's parameters, in the datum's frame
    /// and the order of `model.rs`: position (3), then `kappa` (levelled)
    /// or the rotation vector `w` in the global frame (3), then the scale
    /// where it is free, then the offsets of its later direction sets.
    pub station_covariance: Vec<DMatrix<f64>>,
    pub stations: Vec<StationResult>,
    pub rows: Vec<RowResult>,
    pub bars: Vec<BarResult>,
    pub sigma0: f64,
    pub dof: usize,
    pub global_test: GlobalTest,
    pub report: SolveReport,
    /// Number of unknowns and of non-zeros in the normal matrix.
    pub unknowns: usize,
    pub normal_nonzeros: usize,
    /// Observations rejected by data snooping, in order (statistic: w).
    pub rejected: Vec<Rejection<RejectedRow>>,
    /// Robust estimation: the number of adjustments it took, and whether
    /// the weights settled before the limit.
    pub robust_rounds: Option<usize>,
    pub robust_converged: bool,
    /// Monte Carlo 3x3 covariance of every point (a priori: the noise is
    /// drawn from the weights), when asked for.
    pub monte_carlo_covariance: Option<Vec<Matrix3<f64>>>,
    /// Variance component estimation, when asked for (`variance.rs`).
    pub variance: Option<super::variance::VarianceEstimation>,
    /// A pre-analysis: nothing measured, so no sigma0, test or residuals.
    pub pre_analysis: bool,
    /// Whether the covariances were computed (setting `covariance` not
    /// none); without, every covariance, ellipsoid and bar sigma is NaN.
    pub covariance: bool,
    /// Whether the rows' reliability was (setting `reliability`); without,
    /// every redundancy number is NaN and no row has w or an MDB.
    pub reliability: bool,
}

impl Adjustment {
    /// The 3x3 covariance of station `s`'s position.
    pub fn station_position_covariance(&self, s: usize) -> Matrix3<f64> {
        self.station_covariance[s]
            .fixed_view::<3, 3>(0, 0)
            .into_owned()
    }
}
