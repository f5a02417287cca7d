//! The adjustment: weights, datum, a sparse Levenberg-Marquardt solver
//! ([LiQuLi2020] eqs. 15-20, with Marquardt's diagonal scaling) on the
//! normal equations `N = J^T W J`, and the statistics of the result.
//!
//! The unknowns are the free coordinates of every point and the pose
//! parameters of every station (`model.rs`). A datum is a set of coordinates
//! held fixed (track, free) or the control points; the free datum is solved
//! with a minimal set held fixed and then carried to the inner constraints
//! over the markers by an S-transformation, points and covariances alike.

use super::initial::{self, local_point};
use super::model::{Component, Pose, MAX_STATION_PARAMS};
use super::selinv::SelectedInverse;
use super::sparse::SparseSpd;
use super::types::*;
use crate::conventions::rot_z;
use crate::{Error, InputProblem, Result};
use nalgebra::{DMatrix, Matrix3, Vector3};
use statrs::distribution::{ChiSquared, ContinuousCDF};

const NONE: usize = usize::MAX;
/// Most unknowns in one block: a station and a point.
const MAX_BLOCK: usize = MAX_STATION_PARAMS + 3;

/// What a scalar observation row measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RowKind {
    /// A component of observation `obs`.
    Reading { obs: usize, component: Component },
    /// The length of scale bar `bar` (constraint bars only).
    Bar { bar: usize },
    /// Coordinate `axis` of weighted control point `point`.
    Control { point: usize, axis: usize },
}

#[derive(Clone, Debug)]
struct Row {
    kind: RowKind,
    /// Measured value (zenith angles corrected for refraction).
    value: f64,
    sigma: f64,
}

/// The result of one scalar observation.
#[derive(Clone, Debug)]
pub struct RowResult {
    pub kind: RowKind,
    /// Measured minus adjusted (radians for angles, mm for lengths).
    pub residual: f64,
    pub sigma: f64,
    /// Redundancy number r = 1 - (J Q J^T)_ii / sigma_i^2.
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
    /// Baarda's bias-to-noise ratio delta0 sqrt((1 - r) / r): an undetected
    /// bias of MDB size moves any function of the unknowns by at most this
    /// many of its standard deviations.
    pub bnr: Option<f64>,
    /// Robust estimation: the factor the final adjustment multiplied the
    /// row's weight by (1 without robust estimation); `w` is then the
    /// normalised residual with the stated sigma, `sigma` the stated one.
    pub weight_factor: f64,
}

#[derive(Clone, Debug)]
pub struct StationResult {
    pub t: Vector3<f64>,
    pub rotation: Matrix3<f64>,
    pub scale: f64,
}

#[derive(Clone, Debug)]
pub struct BarResult {
    pub adjusted_mm: f64,
    /// Adjusted minus calibrated.
    pub error_mm: f64,
    /// Standard deviation of the adjusted length.
    pub sigma_mm: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Termination {
    /// The step or the relative decrease of the cost fell below the tolerance.
    Converged,
    MaxIterations,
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

#[derive(Clone, Debug)]
pub struct Adjustment {
    pub points: Vec<Vector3<f64>>,
    /// A-posteriori 3x3 covariance of every point (sigma0^2 Q).
    pub point_covariance: Vec<Matrix3<f64>>,
    /// Every point's confidence ellipsoid at `confidence`.
    pub point_ellipsoids: Vec<Ellipsoid>,
    /// Earth model `sphere`: every point's height above the sphere through
    /// the origin, `|X - c| - R`.
    pub heights: Option<Vec<f64>>,
    /// A-posteriori 3x3 covariance of every station's position (before an
    /// S-transformation to the free datum, which moves only the points').
    pub station_position_covariance: Vec<Matrix3<f64>>,
    pub stations: Vec<StationResult>,
    pub rows: Vec<RowResult>,
    pub bars: Vec<BarResult>,
    pub sigma0: f64,
    pub dof: usize,
    /// Weighted sum of squared residuals (the chi-square statistic, a priori sigma0 = 1).
    pub cost: f64,
    pub chi2_lower: f64,
    pub chi2_upper: f64,
    pub global_test_passed: bool,
    pub iterations: usize,
    pub termination: Termination,
    pub cost_history: Vec<f64>,
    /// Number of unknowns and of non-zeros in the normal matrix.
    pub unknowns: usize,
    pub normal_nonzeros: usize,
    /// Observations rejected by data snooping, in order, and the critical |w|.
    pub rejected: Vec<Rejection>,
    pub critical_w: Option<f64>,
    /// Robust estimation: the number of adjustments it took, and whether
    /// the weights settled before `max_rounds`.
    pub robust_rounds: Option<usize>,
    pub robust_converged: bool,
    /// Monte Carlo 3x3 covariance of every point (a priori: the noise is
    /// drawn from the weights), when asked for.
    pub monte_carlo_covariance: Option<Vec<Matrix3<f64>>>,
}

/// Validate, weight and correct the readings into scalar rows.
fn rows(net: &Network, settings: &Settings) -> Result<Vec<Row>> {
    let mut out = Vec::new();
    let mut problems = Vec::new();
    let lagrange = (settings.weighting == Weighting::Lagrange).then(|| lagrange_weights(net));
    for (i, o) in net.observations.iter().enumerate() {
        let inst = &net.instruments[net.stations[o.station].instrument];
        let n = f64::from(o.n.max(1)).sqrt();
        let full = local_point(&o.reading);
        let mut push = |component: Component,
                        value: f64,
                        instrument: f64,
                        type_a: Option<f64>,
                        unit: f64| {
            let sigma = match settings.weighting {
                Weighting::Instrument => Some(instrument),
                Weighting::TypeA => type_a.map(|s| s / n),
                Weighting::Combined => Some(type_a.map_or(instrument, |s| instrument.hypot(s / n))),
                // [LiQuLi2020] eq. (12): the weight multiplies the residual, in mm.
                Weighting::Lagrange => lagrange.as_ref().and_then(|w| w[i]).map(|w| unit / w),
            };
            match sigma {
                Some(s) if s > 0.0 && s.is_finite() => out.push(Row {
                    kind: RowKind::Reading { obs: i, component },
                    value,
                    sigma: s,
                }),
                _ => problems.push(InputProblem {
                    field: "observations".into(),
                    index: i,
                    reason: format!(
                        "no usable standard deviation for {} under {:?} weighting (the s_* column of the \
                         repeats, or a positive instrument uncertainty)",
                        component.as_str(),
                        settings.weighting
                    ),
                }),
            }
        };
        match &o.reading {
            Reading::Spherical {
                hz_rad,
                v_rad,
                sd_mm,
                s_hz_rad,
                s_v_rad,
                s_sd_mm,
            } => {
                let sd_for_units = sd_mm.or_else(|| full.map(|x| x.norm())).unwrap_or(1.0);
                let sin_v = v_rad.map_or(1.0, |v| v.sin().abs().max(1e-3));
                if let Some(hz) = hz_rad {
                    push(
                        Component::Hz,
                        *hz,
                        inst.angle_rad,
                        *s_hz_rad,
                        1.0 / (sd_for_units * sin_v),
                    );
                }
                if let Some(v) = v_rad {
                    let mut v = *v;
                    if let (
                        EarthModel::Sphere {
                            radius_mm,
                            refraction_k,
                        },
                        true,
                        Some(sd),
                    ) = (settings.earth, net.stations[o.station].levelled, sd_mm)
                    {
                        // DATAMODEL: v_observed = v_geometric - k d / (2R), d = sd sin v.
                        v += refraction_k * sd * v.sin() / (2.0 * radius_mm);
                    }
                    push(
                        Component::V,
                        v,
                        inst.angle_rad,
                        *s_v_rad,
                        1.0 / sd_for_units,
                    );
                }
                if let Some(sd) = sd_mm {
                    push(
                        Component::Sd,
                        *sd,
                        inst.distance_a_mm + inst.distance_b_ppm * 1e-6 * sd,
                        *s_sd_mm,
                        1.0,
                    );
                }
            }
            Reading::Cartesian { xyz_mm, s_xyz_mm } => {
                let sigma = inst.point_a_mm + inst.point_b_ppm * 1e-6 * xyz_mm.norm();
                for (k, c) in [Component::X, Component::Y, Component::Z]
                    .into_iter()
                    .enumerate()
                {
                    push(c, xyz_mm[k], sigma, s_xyz_mm.map(|s| s[k]), 1.0);
                }
            }
        }
    }
    for (b, bar) in net.scale_bars.iter().enumerate() {
        if bar.use_ == BarUse::Constraint {
            out.push(Row {
                kind: RowKind::Bar { bar: b },
                value: bar.length_mm,
                sigma: bar.sigma_mm,
            });
        }
    }
    if settings.datum == Datum::Control {
        for (p, point) in net.points.iter().enumerate() {
            if let (Some(s), Some(xyz)) = (point.control_sigma_mm, point.approx) {
                if s > 0.0 {
                    for axis in 0..3 {
                        out.push(Row {
                            kind: RowKind::Control { point: p, axis },
                            value: xyz[axis],
                            sigma: s,
                        });
                    }
                }
            }
        }
    }
    if problems.is_empty() {
        Ok(out)
    } else {
        Err(Error::InvalidInput { problems })
    }
}

/// [LiQuLi2020] eqs. (7)-(11): for every point, the stations that see it get
/// weights proportional to 1 / (u_x^2 + u_y^2 + u_z^2) of their Type A
/// uncertainties of the mean, normalised to sum 1 (the closed form of the
/// Lagrange minimisation). `None` where a reading has no Type A figures.
fn lagrange_weights(net: &Network) -> Vec<Option<f64>> {
    let u2: Vec<Option<f64>> = net
        .observations
        .iter()
        .map(|o| {
            let n = f64::from(o.n.max(1));
            match &o.reading {
                Reading::Cartesian { s_xyz_mm, .. } => s_xyz_mm.map(|s| s.norm_squared() / n),
                Reading::Spherical {
                    v_rad,
                    sd_mm,
                    s_hz_rad,
                    s_v_rad,
                    s_sd_mm,
                    ..
                } => {
                    let (sd, v) = (
                        sd_mm.unwrap_or(0.0),
                        v_rad.unwrap_or(std::f64::consts::FRAC_PI_2),
                    );
                    Some(
                        (s_sd_mm.unwrap_or(0.0).powi(2)
                            + sd * sd
                                * (s_v_rad.unwrap_or(0.0).powi(2)
                                    + (v.sin() * s_hz_rad.unwrap_or(0.0)).powi(2)))
                            / n,
                    )
                    .filter(|u| *u > 0.0)
                }
            }
        })
        .collect();
    let mut total = vec![0.0; net.points.len()];
    for (o, u) in net.observations.iter().zip(&u2) {
        if let Some(u) = u {
            total[o.point] += 1.0 / u;
        }
    }
    net.observations
        .iter()
        .zip(&u2)
        .map(|(o, u)| u.map(|u| (1.0 / u) / total[o.point]))
        .collect()
}

/// Where each unknown lives.
pub(super) struct Layout {
    /// Every point's unknown per axis (NONE: held by the datum).
    pub(super) point: Vec<[usize; 3]>,
    /// Every station's first unknown; its parameters follow.
    pub(super) station: Vec<usize>,
    pub(super) n: usize,
}

impl Layout {
    /// The number of points the datum holds in all three coordinates.
    pub(super) fn fixed_points(&self) -> usize {
        self.point
            .iter()
            .filter(|p| p.iter().all(|i| *i == NONE))
            .count()
    }

    fn new(fixed: &[[bool; 3]], poses: &[Pose]) -> Layout {
        let mut n = 0;
        let mut next = |free: bool| {
            if free {
                n += 1;
                n - 1
            } else {
                NONE
            }
        };
        let point = fixed
            .iter()
            .map(|f| [next(!f[0]), next(!f[1]), next(!f[2])])
            .collect();
        let mut station = Vec::with_capacity(poses.len());
        for p in poses {
            station.push(n);
            n += p.param_count();
        }
        Layout { point, station, n }
    }

    fn describe(&self, net: &Network, poses: &[Pose], i: usize) -> String {
        for (p, idx) in self.point.iter().enumerate() {
            if let Some(axis) = idx.iter().position(|j| *j == i) {
                return format!(
                    "the {} coordinate of point {}",
                    ["x", "y", "z"][axis],
                    net.point_names[p]
                );
            }
        }
        for (s, start) in self.station.iter().enumerate() {
            let k = i.wrapping_sub(*start);
            if k < poses[s].param_count() {
                let what = match (k, poses[s].levelled) {
                    (0..=2, _) => format!("the {} position", ["x", "y", "z"][k]),
                    (3, true) => "the azimuth".to_string(),
                    (3..=5, false) => format!("the rotation about {}", ["x", "y", "z"][k - 3]),
                    _ => "the scale".to_string(),
                };
                return format!("{what} of station {}", net.station_names[s]);
            }
        }
        format!("unknown {i}")
    }
}

/// One linearised block: the rows of one observation (or bar, or control
/// point) and the unknowns they touch.
struct Block {
    idx: [usize; MAX_BLOCK],
    k: usize,
    rows: std::ops::Range<usize>,
}

/// The network being solved.
struct Solver<'a> {
    net: &'a Network,
    earth: EarthModel,
    rows: Vec<Row>,
    layout: Layout,
    blocks: Vec<Block>,
    /// Per block, the value positions of its (a <= b) unknown pairs.
    positions: Vec<Vec<usize>>,
    normal: SparseSpd,
    diag: Vec<usize>,
}

#[derive(Clone)]
struct State {
    points: Vec<Vector3<f64>>,
    poses: Vec<Pose>,
}

/// Where an iteration starts: a state, its linearisation and normal equations.
struct Start {
    state: State,
    lin: Linearised,
    values: Vec<f64>,
    g: Vec<f64>,
}

/// Where the iteration ended.
struct Iterated {
    state: State,
    lin: Linearised,
    cost: f64,
    values: Vec<f64>,
    iterations: usize,
    termination: Termination,
    history: Vec<f64>,
}

/// Residuals and Jacobian rows of every block at a state.
struct Linearised {
    residual: Vec<f64>,
    /// Row-major, MAX_BLOCK entries per row, in the block's unknown order.
    jacobian: Vec<[f64; MAX_BLOCK]>,
}

impl<'a> Solver<'a> {
    fn new(
        net: &'a Network,
        earth: EarthModel,
        rows: Vec<Row>,
        layout: Layout,
        poses: &[Pose],
    ) -> Solver<'a> {
        let mut blocks = Vec::new();
        let mut r = 0;
        while r < rows.len() {
            let start = r;
            let mut idx = [NONE; MAX_BLOCK];
            let k;
            match rows[r].kind {
                RowKind::Reading { obs, .. } => {
                    while r < rows.len()
                        && matches!(rows[r].kind, RowKind::Reading { obs: o, .. } if o == obs)
                    {
                        r += 1;
                    }
                    let o = &net.observations[obs];
                    let np = poses[o.station].param_count();
                    for (j, slot) in idx.iter_mut().take(np).enumerate() {
                        *slot = layout.station[o.station] + j;
                    }
                    idx[np..np + 3].copy_from_slice(&layout.point[o.point]);
                    k = np + 3;
                }
                RowKind::Bar { bar } => {
                    r += 1;
                    let b = &net.scale_bars[bar];
                    idx[0..3].copy_from_slice(&layout.point[b.point_a]);
                    idx[3..6].copy_from_slice(&layout.point[b.point_b]);
                    k = 6;
                }
                RowKind::Control { point, .. } => {
                    while r < rows.len()
                        && matches!(rows[r].kind, RowKind::Control { point: p, .. } if p == point)
                    {
                        r += 1;
                    }
                    idx[0..3].copy_from_slice(&layout.point[point]);
                    k = 3;
                }
            }
            blocks.push(Block {
                idx,
                k,
                rows: start..r,
            });
        }
        let pairs = blocks.iter().flat_map(|b| {
            let idx = b.idx;
            (0..b.k).flat_map(move |a| (a..b.k).map(move |c| (idx[a], idx[c])))
        });
        // Every scale bar's endpoint pair joins the pattern (as structural
        // zeros for check bars), so the selected inverse holds the cross
        // covariance of the two ends without a solve.
        let bar_pairs = net.scale_bars.iter().flat_map(|b| {
            let (pa, pb) = (layout.point[b.point_a], layout.point[b.point_b]);
            (0..3).flat_map(move |i| (0..3).map(move |j| (pa[i], pb[j])))
        });
        let normal = SparseSpd::new(
            layout.n,
            pairs
                .chain(bar_pairs)
                .filter(|(a, c)| *a != NONE && *c != NONE),
        );
        let positions = blocks
            .iter()
            .map(|b| {
                let mut pos = Vec::with_capacity(b.k * (b.k + 1) / 2);
                for a in 0..b.k {
                    for c in a..b.k {
                        pos.push(if b.idx[a] == NONE || b.idx[c] == NONE {
                            NONE
                        } else {
                            normal.position(b.idx[a], b.idx[c])
                        });
                    }
                }
                pos
            })
            .collect();
        let diag = (0..layout.n).map(|i| normal.position(i, i)).collect();
        Solver {
            net,
            earth,
            rows,
            layout,
            blocks,
            positions,
            normal,
            diag,
        }
    }

    fn linearise(&self, s: &State) -> Linearised {
        let mut residual = vec![0.0; self.rows.len()];
        let mut jacobian = vec![[0.0; MAX_BLOCK]; self.rows.len()];
        for b in &self.blocks {
            match self.rows[b.rows.start].kind {
                RowKind::Reading { obs, .. } => {
                    let o = &self.net.observations[obs];
                    let pose = &s.poses[o.station];
                    let np = pose.param_count();
                    let (x, js, jp) = pose.local(&self.earth, &s.points[o.point]);
                    for r in b.rows.clone() {
                        let RowKind::Reading { component, .. } = self.rows[r].kind else {
                            unreachable!()
                        };
                        let (value, g) = component.predict(&x);
                        residual[r] = component.residual(self.rows[r].value, value);
                        let gs = g * js;
                        let gp = g * jp;
                        jacobian[r][..np].copy_from_slice(&gs.as_slice()[..np]);
                        jacobian[r][np..np + 3].copy_from_slice(gp.as_slice());
                    }
                }
                RowKind::Bar { bar } => {
                    let bar = &self.net.scale_bars[bar];
                    let d = s.points[bar.point_b] - s.points[bar.point_a];
                    let len = d.norm();
                    let u = d / len;
                    let r = b.rows.start;
                    residual[r] = self.rows[r].value - len;
                    jacobian[r][0..3].copy_from_slice((-u).as_slice());
                    jacobian[r][3..6].copy_from_slice(u.as_slice());
                }
                RowKind::Control { point, .. } => {
                    for r in b.rows.clone() {
                        let RowKind::Control { axis, .. } = self.rows[r].kind else {
                            unreachable!()
                        };
                        residual[r] = self.rows[r].value - s.points[point][axis];
                        jacobian[r][axis] = 1.0;
                    }
                }
            }
        }
        Linearised { residual, jacobian }
    }

    fn cost(&self, lin: &Linearised) -> f64 {
        lin.residual
            .iter()
            .zip(&self.rows)
            .map(|(r, row)| (r / row.sigma).powi(2))
            .sum()
    }

    /// `N = J^T W J` into pattern-ordered values, and `g = J^T W r`.
    fn normal_equations(&self, lin: &Linearised) -> (Vec<f64>, Vec<f64>) {
        let mut values = vec![0.0; self.normal.nnz()];
        let mut g = vec![0.0; self.layout.n];
        for (b, pos) in self.blocks.iter().zip(&self.positions) {
            for r in b.rows.clone() {
                let w = 1.0 / (self.rows[r].sigma * self.rows[r].sigma);
                let j = &lin.jacobian[r];
                let mut p = 0;
                for a in 0..b.k {
                    if b.idx[a] != NONE {
                        g[b.idx[a]] += j[a] * w * lin.residual[r];
                    }
                    for c in a..b.k {
                        if pos[p] != NONE {
                            values[pos[p]] += j[a] * w * j[c];
                        }
                        p += 1;
                    }
                }
            }
        }
        (values, g)
    }

    fn step(&self, s: &State, delta: &[f64]) -> State {
        let mut next = s.clone();
        for (p, idx) in self.layout.point.iter().enumerate() {
            for axis in 0..3 {
                if idx[axis] != NONE {
                    next.points[p][axis] += delta[idx[axis]];
                }
            }
        }
        for (st, start) in self.layout.station.iter().enumerate() {
            let np = next.poses[st].param_count();
            next.poses[st].update(&delta[*start..start + np]);
        }
        next
    }

    /// The linearisation and normal equations at a state: where an
    /// iteration starts.
    fn start(&self, state: State) -> Start {
        let lin = self.linearise(&state);
        let (values, g) = self.normal_equations(&lin);
        Start {
            state,
            lin,
            values,
            g,
        }
    }

    /// Levenberg-Marquardt with Marquardt's scaling and Nielsen's update of mu,
    /// from `start` to the solution.
    fn iterate(&mut self, start: Start, settings: &Settings) -> Iterated {
        let Start {
            mut state,
            mut lin,
            mut values,
            mut g,
        } = start;
        let mut cost = self.cost(&lin);
        let mut mu = 1e-8;
        let mut nu = 2.0;
        let mut history = vec![cost];
        let mut iterations = 0;
        let mut termination = Termination::MaxIterations;
        let extent = state
            .points
            .iter()
            .map(|p| (p - state.points[0]).norm())
            .fold(1.0, f64::max);
        while iterations < settings.max_iterations {
            iterations += 1;
            let mut damped = values.clone();
            for &d in &self.diag {
                damped[d] += mu * values[d].max(f64::MIN_POSITIVE);
            }
            self.normal.factorize(&damped);
            let mut delta = g.clone();
            self.normal.solve(&mut delta);
            let trial = self.step(&state, &delta);
            let trial_lin = self.linearise(&trial);
            let trial_cost = self.cost(&trial_lin);
            let predicted: f64 = delta
                .iter()
                .zip(&g)
                .enumerate()
                .map(|(i, (d, gi))| d * (gi + mu * values[self.diag[i]] * d))
                .sum();
            let rho = (cost - trial_cost) / predicted.max(f64::MIN_POSITIVE);
            let step_size = delta.iter().fold(0.0_f64, |m, d| m.max(d.abs())) / extent;
            if rho > 0.0 && trial_cost <= cost {
                let decrease = (cost - trial_cost) / cost.max(f64::MIN_POSITIVE);
                state = trial;
                lin = trial_lin;
                cost = trial_cost;
                history.push(cost);
                (values, g) = self.normal_equations(&lin);
                // Nielsen (1999), with a faster fall (up to 10x) once steps are good:
                // weakly determined directions (heights on the sphere over tens of
                // km) otherwise creep under a damping they no longer need.
                mu = (mu * 0.1_f64.max(1.0 - (2.0 * rho - 1.0).powi(3))).max(1e-16);
                nu = 2.0;
                if step_size < settings.tolerance || decrease < settings.tolerance * 1e-3 {
                    termination = Termination::Converged;
                    break;
                }
            } else {
                if step_size < settings.tolerance {
                    termination = Termination::Converged;
                    break;
                }
                mu *= nu;
                nu *= 2.0;
            }
        }
        Iterated {
            state,
            lin,
            cost,
            values,
            iterations,
            termination,
            history,
        }
    }

    /// Factorise the undamped normal matrix and name every unknown whose
    /// pivot vanishes: the motions the data leave free.
    fn check_defect(&mut self, values: &[f64], s: &State) -> Result<()> {
        self.normal.factorize(values);
        let pivots = self.normal.pivots();
        // A vanishing (or negative, or NaN) pivot: nothing determines it.
        let zero: Vec<usize> = (0..self.layout.n)
            .filter(|i| {
                pivots[*i].partial_cmp(&(1e-10 * values[self.diag[*i]]))
                    != Some(std::cmp::Ordering::Greater)
            })
            .collect();
        if zero.is_empty() {
            return Ok(());
        }
        // Name the motions the null space holds; the unknowns whose pivots
        // vanished, if that cannot be done.
        let finite = values.iter().all(|v| v.is_finite());
        let mut free_motions = if finite {
            let null = super::defect::null_vectors(&mut self.normal, values, &zero);
            super::defect::describe(self.net, &self.layout, &s.points, &null)
        } else {
            Vec::new()
        };
        free_motions.dedup();
        if free_motions.is_empty() {
            free_motions = zero
                .iter()
                .map(|i| self.layout.describe(self.net, &s.poses, *i))
                .collect();
        }
        Err(Error::DatumDefect { free_motions })
    }
}

fn rotate_network(state: &mut State, origin: &Vector3<f64>, angle: f64, earth: &EarthModel) {
    // X' = Rz(angle) (X - origin): points and station poses alike.
    let r = rot_z(angle);
    for p in &mut state.points {
        *p = r * (*p - origin);
    }
    for pose in &mut state.poses {
        let rot = pose.rotation(earth);
        pose.t = r * (pose.t - origin);
        if pose.levelled {
            pose.kappa += angle;
        } else {
            pose.r = r * rot;
        }
    }
}

/// The markers (or every point, if none is a marker).
fn datum_points(net: &Network) -> Vec<usize> {
    let markers: Vec<usize> = (0..net.points.len())
        .filter(|p| net.points[*p].role == Role::Marker)
        .collect();
    if markers.is_empty() {
        (0..net.points.len()).collect()
    } else {
        markers
    }
}

/// A minimal set of coordinates to hold for the free datum: the first datum
/// point (3), then components of the farthest one (2, or 1 when the stations
/// are levelled), then one of a third point off their line (not levelled).
fn minimal_fixing(
    net: &Network,
    points: &[Vector3<f64>],
    levelled: bool,
    scale_free: bool,
) -> Vec<[bool; 3]> {
    let mut fixed = vec![[false; 3]; points.len()];
    let candidates = datum_points(net);
    let a = candidates[0];
    fixed[a] = [true; 3];
    let far = *candidates
        .iter()
        .max_by(|i, j| {
            (points[**i] - points[a])
                .norm()
                .total_cmp(&(points[**j] - points[a]).norm())
        })
        .unwrap();
    let u = (points[far] - points[a]).normalize();
    if levelled {
        // Rotation about the vertical: the horizontal component across the line.
        fixed[far][if u.x.abs() > u.y.abs() { 1 } else { 0 }] = true;
    } else {
        let dominant = u.iamax();
        for (axis, f) in fixed[far].iter_mut().enumerate() {
            *f = axis != dominant;
        }
        // Rotation about the line a-far: the point that it moves most, along
        // the axis it moves it most.
        let (c, d) = candidates
            .iter()
            .map(|c| (*c, u.cross(&(points[*c] - points[a]))))
            .max_by(|x, y| x.1.norm().total_cmp(&y.1.norm()))
            .unwrap();
        fixed[c][d.iamax()] = true;
    }
    if scale_free {
        fixed[far] = [true; 3];
    }
    fixed
}

/// The least-squares redundancy below which robust estimation leaves an
/// observation's weight alone.
pub const ROBUST_MIN_REDUNDANCY: f64 = 0.1;

/// Robust estimation has settled when no point moves by more than this
/// many of its standard deviations from one adjustment to the next.
pub const ROBUST_SETTLED_SD: f64 = 0.01;

/// Robust estimation by iteratively reweighted least squares ([`Robust`]).
fn robust_adjust(
    net: &Network,
    settings: &Settings,
    all: Vec<Row>,
    robust: Robust,
) -> Result<Adjustment> {
    use std::collections::HashMap;
    let stated: HashMap<RowKind, f64> = all.iter().map(|r| (r.kind, r.sigma)).collect();
    let mut factor: HashMap<RowKind, f64> = all.iter().map(|r| (r.kind, 1.0)).collect();
    // The redundancy numbers of the least-squares adjustment normalise the
    // residuals throughout: with the reweighted ones, the observations that
    // check a downweighted one lose redundancy, their normalised residuals
    // grow, and the downweighting cascades.
    let mut redundancy: HashMap<RowKind, f64> = HashMap::new();
    // An observation little else checks keeps its weight: taking it away
    // lets its point drift, its residual grow, and its weight fall further.
    let factor_of = |phase: &Robust, w: Option<f64>, red: f64| match w {
        Some(u) if red > ROBUST_MIN_REDUNDANCY => phase.factor(u).max(1e-12),
        _ => 1.0,
    };
    // A redescending function (Danish) needs a good start: Huber's with the
    // same k until it nearly settles (or for 10 adjustments), then its own.
    let mut phase = Robust {
        kind: RobustKind::Huber,
        ..robust
    };
    let mut previous: Option<Vec<Vector3<f64>>> = None;
    for round in 1..=robust.max_rounds {
        let rows = all
            .iter()
            .map(|r| Row {
                sigma: r.sigma / factor[&r.kind].sqrt(),
                ..r.clone()
            })
            .collect();
        let mut adj = adjust_rows(net, settings, rows)?;
        let mut change: f64 = 0.0;
        let mut next = factor.clone();
        for r in &mut adj.rows {
            let sigma = stated[&r.kind];
            let red = *redundancy.entry(r.kind).or_insert(r.redundancy);
            r.w = (red > 1e-9).then(|| r.residual / (sigma * red.sqrt()));
            r.weight_factor = factor[&r.kind];
            r.sigma = sigma;
            let f = factor_of(&phase, r.w, red);
            change = change.max((f - r.weight_factor).abs());
            next.insert(r.kind, f);
        }
        // How far the points moved in this round, in their standard deviations.
        let moved = previous.as_ref().map_or(f64::INFINITY, |before| {
            adj.points
                .iter()
                .zip(before)
                .zip(&adj.point_covariance)
                .flat_map(|((x, b), c)| {
                    (0..3)
                        .filter(move |k| c[(*k, *k)] > 0.0)
                        .map(move |k| (x[k] - b[k]).abs() / c[(k, k)].sqrt())
                })
                .fold(0.0, f64::max)
        });
        previous = Some(adj.points.clone());
        // The weights of large blunders settle slowly (Huber's k / |u| by
        // little each round) after the points have: settled is either. For
        // the start of a redescending function, nearly settled is enough.
        let settled = change < 1e-3 || moved < ROBUST_SETTLED_SD;
        if phase.kind != robust.kind && (change < 1e-2 || moved < ROBUST_SETTLED_SD || round >= 10)
        {
            phase = robust;
            change = 1.0;
            for r in &adj.rows {
                next.insert(r.kind, factor_of(&phase, r.w, redundancy[&r.kind]));
            }
        }
        if (settled && phase.kind == robust.kind && change < 1.0) || round == robust.max_rounds {
            adj.robust_rounds = Some(round);
            adj.robust_converged = settled;
            return Ok(adj);
        }
        factor = next;
    }
    unreachable!("max_rounds >= 1")
}

/// The points a row measures.
fn observed_points(net: &Network, kind: RowKind) -> impl Iterator<Item = usize> {
    let (a, b) = match kind {
        RowKind::Reading { obs, .. } => (net.observations[obs].point, None),
        RowKind::Bar { bar } => (
            net.scale_bars[bar].point_a,
            Some(net.scale_bars[bar].point_b),
        ),
        RowKind::Control { point, .. } => (point, None),
    };
    std::iter::once(a).chain(b)
}

/// An observation rejected by data snooping.
#[derive(Clone, Debug)]
pub struct Rejection {
    pub kind: RowKind,
    /// Its normalised residual when it was rejected.
    pub w: f64,
    /// The residual (measured minus adjusted) then.
    pub residual: f64,
    /// 1 for the first rejection.
    pub round: usize,
}

/// Adjust the network; with `settings.snooping`, reject blunders one at a
/// time (largest |w| first) and adjust again, until no |w| exceeds the
/// critical value or `max_rejections` is reached.
pub fn adjust(net: &Network, settings: &Settings) -> Result<Adjustment> {
    let all = rows(net, settings)?;
    if let Some(robust) = settings.robust {
        if settings.snooping.is_some() {
            return Err(Error::UnknownOption {
                option: "robust",
                value: "with snooping".into(),
                expected: "data snooping or robust estimation, not both",
            });
        }
        return robust_adjust(net, settings, all, robust);
    }
    let Some(snooping) = settings.snooping else {
        return adjust_rows(net, settings, all);
    };
    let normal = statrs::distribution::Normal::new(0.0, 1.0).expect("standard normal");
    let critical = normal.inverse_cdf(1.0 - snooping.significance / 2.0);
    let mut rejected: Vec<Rejection> = Vec::new();
    loop {
        let active: Vec<Row> = all
            .iter()
            .filter(|r| !rejected.iter().any(|x| x.kind == r.kind))
            .cloned()
            .collect();
        let mut adj = adjust_rows(net, settings, active)?;
        // Only what something checks is tested (the rows with an MDB):
        // removing an observation with next to no redundancy takes away what
        // alone determines its point in some direction.
        let worst = adj
            .rows
            .iter()
            .filter(|r| r.mdb.is_some())
            .filter_map(|r| r.w.map(|w| (w, r)))
            .max_by(|a, b| a.0.abs().total_cmp(&b.0.abs()));
        match worst {
            Some((w, r)) if w.abs() > critical && rejected.len() < snooping.max_rejections => {
                rejected.push(Rejection {
                    kind: r.kind,
                    w,
                    residual: r.residual,
                    round: rejected.len() + 1,
                });
            }
            _ => {
                adj.rejected = rejected;
                adj.critical_w = Some(critical);
                return Ok(adj);
            }
        }
    }
}

fn adjust_rows(net: &Network, settings: &Settings, rows: Vec<Row>) -> Result<Adjustment> {
    let earth = settings.earth;
    let start = initial::chain(net, &earth)?;
    let mut state = State {
        points: start.points,
        poses: start.poses,
    };
    let any_levelled = net.stations.iter().any(|s| s.levelled);
    let scale_free = net.stations.iter().all(|s| s.free_scale)
        && !net.scale_bars.iter().any(|b| b.use_ == BarUse::Constraint);
    let mut fixed = vec![[false; 3]; net.points.len()];
    match &settings.datum {
        Datum::Track { first, last } => {
            if !any_levelled {
                return Err(Error::DatumDefect {
                    free_motions: vec![
                        "the rotations about x and y: the track datum needs at least one levelled \
                                        station to say which way is up"
                            .into(),
                    ],
                });
            }
            let origin = state.points[*first];
            let d = state.points[*last] - origin;
            rotate_network(&mut state, &origin, -d.y.atan2(d.x), &earth);
            state.points[*first] = Vector3::zeros();
            state.points[*last].y = 0.0;
            fixed[*first] = [true; 3];
            fixed[*last][1] = true;
        }
        Datum::Control => {
            let control: Vec<usize> = (0..net.points.len())
                .filter(|p| {
                    net.points[*p].control_sigma_mm.is_some() && net.points[*p].approx.is_some()
                })
                .collect();
            let needed = if any_levelled { 2 } else { 3 };
            if control.len() < needed {
                return Err(Error::DatumDefect {
                    free_motions: vec![format!(
                        "the position and orientation of the network: the control datum needs at least {needed} \
                         control points with coordinates, {} given",
                        control.len()
                    )],
                });
            }
            move_to_control(&mut state, net, &control, any_levelled, &earth)?;
            for p in control {
                if net.points[p].control_sigma_mm == Some(0.0) {
                    fixed[p] = [true; 3];
                    state.points[p] = net.points[p].approx.unwrap();
                }
            }
        }
        Datum::Free => {
            if any_levelled {
                // The sphere's centre is tied to the frame's origin, so the
                // free datum starts from the track frame (origin at the first
                // datum point, +X towards the last) and the inner constraints
                // then move it by no more than the adjustment's corrections.
                let datum = datum_points(net);
                let (first, last) = (datum[0], datum[datum.len() - 1]);
                let origin = state.points[first];
                let d = state.points[last] - origin;
                rotate_network(&mut state, &origin, -d.y.atan2(d.x), &earth);
            }
            fixed = minimal_fixing(net, &state.points, any_levelled, scale_free);
        }
    }
    let approx = state.points.clone();
    let layout = Layout::new(&fixed, &state.poses);
    let mut solver = Solver::new(net, earth, rows, layout, &state.poses);
    let n = solver.layout.n;
    let nrows = solver.rows.len();
    if nrows <= n {
        return Err(Error::DatumDefect {
            free_motions: vec![format!(
                "the network as a whole: {nrows} observations for {n} unknowns"
            )],
        });
    }

    let start = solver.start(state);
    solver.check_defect(&start.values, &start.state)?;
    let Iterated {
        state: solved,
        lin,
        cost,
        values,
        iterations,
        termination,
        history,
    } = solver.iterate(start, settings);
    let mut state = solved;

    // Covariance: the undamped normal matrix at the solution.
    solver.check_defect(&values, &state)?;
    let z = SelectedInverse::new(&solver.normal.factor());
    let dof = nrows - n;
    let sigma0 = (cost / dof as f64).sqrt();
    let variance = if settings.a_priori {
        1.0
    } else {
        sigma0 * sigma0
    };
    let cofactor = |a: usize, b: usize| -> f64 {
        if a == NONE || b == NONE {
            0.0
        } else {
            z.get(a, b).expect("block on the pattern")
        }
    };
    let mut point_cofactor: Vec<Matrix3<f64>> = solver
        .layout
        .point
        .iter()
        .map(|idx| Matrix3::from_fn(|r, c| cofactor(idx[r], idx[c])))
        .collect();

    let station_cofactor: Vec<Matrix3<f64>> = solver
        .layout
        .station
        .iter()
        .map(|s| Matrix3::from_fn(|r, c| cofactor(s + r, s + c)))
        .collect();

    // Redundancy numbers and normalised residuals from the same blocks.
    let mut results = Vec::with_capacity(nrows);
    let delta0 = settings.reliability_delta0();
    for b in &solver.blocks {
        for r in b.rows.clone() {
            let j = &lin.jacobian[r];
            let mut q = 0.0;
            for a in 0..b.k {
                for c in 0..b.k {
                    q += j[a] * cofactor(b.idx[a], b.idx[c]) * j[c];
                }
            }
            let sigma = solver.rows[r].sigma;
            let redundancy = 1.0 - q / (sigma * sigma);
            let residual = lin.residual[r];
            let mdb = (redundancy > 1e-3).then(|| delta0 * sigma / redundancy.sqrt());
            // The bias moves the unknowns by Q j^T mdb / sigma^2; its points' rows of Q are in the block.
            let mdb_effect_mm = mdb.map(|m| {
                observed_points(net, solver.rows[r].kind)
                    .map(|p| {
                        let idx = solver.layout.point[p];
                        let shift = Vector3::from_fn(|axis, _| {
                            (0..b.k)
                                .map(|a| cofactor(idx[axis], b.idx[a]) * j[a])
                                .sum::<f64>()
                                * m
                                / (sigma * sigma)
                        });
                        shift.norm()
                    })
                    .fold(0.0, f64::max)
            });
            results.push(RowResult {
                kind: solver.rows[r].kind,
                residual,
                sigma,
                redundancy,
                w: (redundancy > 1e-9).then(|| residual / (sigma * redundancy.sqrt())),
                mdb,
                mdb_effect_mm,
                bnr: mdb.map(|_| delta0 * ((1.0 - redundancy).max(0.0) / redundancy).sqrt()),
                weight_factor: 1.0,
            });
        }
    }

    // Scale bars: the cross term of the two ends, on the pattern by construction.
    let mut bar_cofactor: Vec<Matrix3<f64>> = net
        .scale_bars
        .iter()
        .map(|bar| {
            let (ia, ib) = (
                solver.layout.point[bar.point_a],
                solver.layout.point[bar.point_b],
            );
            Matrix3::from_fn(|r, c| cofactor(ia[r], ib[c]))
        })
        .collect();

    let free = (settings.datum == Datum::Free).then(|| FreeDatum {
        datum: datum_points(net),
        approx: approx.clone(),
        levelled: any_levelled,
        scale_free,
    });
    let monte_carlo_covariance = settings.monte_carlo.map(|mc| {
        monte_carlo(
            net,
            settings,
            &solver,
            &state,
            &lin,
            &fixed,
            free.as_ref(),
            mc,
        )
    });
    if let Some(free) = &free {
        s_transform(
            &mut solver,
            net,
            &mut state,
            free,
            &mut point_cofactor,
            &mut bar_cofactor,
        );
    }

    let bars = net
        .scale_bars
        .iter()
        .zip(&bar_cofactor)
        .map(|(bar, cross)| {
            let d = state.points[bar.point_b] - state.points[bar.point_a];
            let u = d.normalize();
            let q = point_cofactor[bar.point_a] + point_cofactor[bar.point_b]
                - cross
                - cross.transpose();
            BarResult {
                adjusted_mm: d.norm(),
                error_mm: d.norm() - bar.length_mm,
                sigma_mm: (variance * u.dot(&(q * u))).max(0.0).sqrt(),
            }
        })
        .collect();
    let chi2 = ChiSquared::new(dof as f64).expect("dof > 0");
    let alpha = 1.0 - settings.confidence;
    let (lower, upper) = (
        chi2.inverse_cdf(alpha / 2.0),
        chi2.inverse_cdf(1.0 - alpha / 2.0),
    );
    let point_covariance: Vec<Matrix3<f64>> = point_cofactor.iter().map(|q| q * variance).collect();
    let k3 = ChiSquared::new(3.0)
        .expect("3 dof")
        .inverse_cdf(settings.confidence)
        .sqrt();
    let point_ellipsoids = point_covariance
        .iter()
        .map(|c| Ellipsoid::of(c, k3))
        .collect();
    let heights = match earth {
        EarthModel::Sphere { radius_mm, .. } => {
            let c = earth.centre().expect("sphere");
            Some(
                state
                    .points
                    .iter()
                    .map(|x| (x - c).norm() - radius_mm)
                    .collect(),
            )
        }
        EarthModel::Flat => None,
    };
    Ok(Adjustment {
        stations: state
            .poses
            .iter()
            .map(|p| StationResult {
                t: p.t,
                rotation: p.rotation(&earth),
                scale: p.s,
            })
            .collect(),
        points: state.points,
        point_covariance,
        point_ellipsoids,
        heights,
        station_position_covariance: station_cofactor.iter().map(|q| q * variance).collect(),
        rows: results,
        bars,
        sigma0,
        dof,
        cost,
        chi2_lower: lower,
        chi2_upper: upper,
        global_test_passed: (lower..=upper).contains(&cost),
        iterations,
        termination,
        cost_history: history,
        unknowns: n,
        normal_nonzeros: solver.normal.nnz(),
        rejected: Vec::new(),
        critical_w: None,
        robust_rounds: None,
        robust_converged: false,
        monte_carlo_covariance,
    })
}

/// Monte Carlo point covariances: every sample perturbs the adjusted
/// observations with noise from their standard deviations and iterates from
/// the solution; the covariance is taken about the solution (the expectation
/// of the perturbed estimates to first order). Each thread keeps one solver
/// (pattern and symbolic analysis reused) for its samples. With a free
/// datum, every sample and the solution are compared in its frame (the
/// S-transformation's motion applied to each).
#[allow(clippy::too_many_arguments)]
fn monte_carlo(
    net: &Network,
    settings: &Settings,
    base: &Solver<'_>,
    state: &State,
    lin: &Linearised,
    fixed: &[[bool; 3]],
    free: Option<&FreeDatum>,
    mc: MonteCarlo,
) -> Vec<Matrix3<f64>> {
    let in_datum = |points: &[Vector3<f64>]| -> Vec<Vector3<f64>> {
        match free {
            Some(f) => {
                let m = f.motion(points);
                points.iter().map(|x| m.apply(x)).collect()
            }
            None => points.to_vec(),
        }
    };
    let reference = in_datum(&state.points);
    use rand::{rngs::StdRng, Rng, SeedableRng};
    use rand_distr::StandardNormal;
    let predicted: Vec<f64> = base
        .rows
        .iter()
        .zip(&lin.residual)
        .map(|(r, v)| r.value - v)
        .collect();
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .clamp(1, 8);
    let per = mc.samples.div_ceil(threads);
    let parts: Vec<Vec<Matrix3<f64>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let (predicted, reference, in_datum) = (&predicted, &reference, &in_datum);
                scope.spawn(move || {
                    let count = per.min(mc.samples.saturating_sub(t * per));
                    let layout = Layout::new(fixed, &state.poses);
                    let mut solver =
                        Solver::new(net, base.earth, base.rows.clone(), layout, &state.poses);
                    let mut rng = StdRng::seed_from_u64(mc.seed.wrapping_add(t as u64));
                    let mut sums = vec![Matrix3::zeros(); state.points.len()];
                    for _ in 0..count {
                        for (row, p) in solver.rows.iter_mut().zip(predicted) {
                            row.value = p + row.sigma * rng.sample::<f64, _>(StandardNormal);
                        }
                        let start = solver.start(state.clone());
                        let out = solver.iterate(start, settings);
                        let sample = in_datum(&out.state.points);
                        for (sum, (x, x0)) in sums.iter_mut().zip(sample.iter().zip(reference)) {
                            let d = x - x0;
                            *sum += d * d.transpose();
                        }
                    }
                    sums
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("Monte Carlo thread"))
            .collect()
    });
    let mut total = vec![Matrix3::zeros(); state.points.len()];
    for part in parts {
        for (t, p) in total.iter_mut().zip(part) {
            *t += p;
        }
    }
    total.iter().map(|t| t / mc.samples as f64).collect()
}

/// Carry the initial chain into the frame of the control points: a
/// rotation about the vertical and a translation with levelled stations
/// (closed form), a rigid fit otherwise.
fn move_to_control(
    state: &mut State,
    net: &Network,
    control: &[usize],
    levelled: bool,
    earth: &EarthModel,
) -> Result<()> {
    let local: Vec<_> = control.iter().map(|p| state.points[*p]).collect();
    let known: Vec<_> = control
        .iter()
        .map(|p| net.points[*p].approx.unwrap())
        .collect();
    let (r, t) = if levelled {
        let (angle, t) = initial::levelled_fit(&local, &known);
        (rot_z(angle), t)
    } else {
        let f = crate::transform::fit(
            &local,
            &known,
            None,
            None,
            crate::transform::Model::Rigid,
            crate::transform::Method::Ls,
            &Default::default(),
        )?;
        (
            f.transform.rotation().expect("rigid"),
            f.transform.translation(),
        )
    };
    for p in &mut state.points {
        *p = r * *p + t;
    }
    for pose in &mut state.poses {
        let rot = pose.rotation(earth);
        pose.t = r * pose.t + t;
        if pose.levelled {
            pose.kappa += r[(1, 0)].atan2(r[(0, 0)]);
        } else {
            pose.r = r * rot;
        }
    }
    Ok(())
}

/// The displacements of the motions of a whole network at a point `d`
/// from their centre: translations, rotations (about z only when
/// `levelled`) and, with `scale`, a change of scale; one vector each.
pub(super) fn motion_basis(d: &Vector3<f64>, levelled: bool, scale: bool) -> Vec<Vector3<f64>> {
    let mut cols: Vec<Vector3<f64>> = vec![Vector3::x(), Vector3::y(), Vector3::z()];
    if levelled {
        cols.push(Vector3::z().cross(d));
    } else {
        cols.extend([
            Vector3::x().cross(d),
            Vector3::y().cross(d),
            Vector3::z().cross(d),
        ]);
    }
    if scale {
        cols.push(*d);
    }
    cols
}

/// The free datum's motions at a point, about `centre`; one column each.
fn motion_columns(centre: &Vector3<f64>, x: &Vector3<f64>, free: &FreeDatum) -> DMatrix<f64> {
    let cols = motion_basis(&(x - centre), free.levelled, free.scale_free);
    DMatrix::from_fn(3, cols.len(), |r, c| cols[c][r])
}

/// What the free datum's S-transformation needs: the datum points, their
/// approximate coordinates, and which motions are free.
#[derive(Clone)]
struct FreeDatum {
    datum: Vec<usize>,
    approx: Vec<Vector3<f64>>,
    levelled: bool,
    scale_free: bool,
}

/// The motion carrying a solution to the inner constraints: least squares
/// of G xi = approx - x over the datum points, about their centroid.
struct Motion {
    centre: Vector3<f64>,
    t: Vector3<f64>,
    w: Vector3<f64>,
    r: Matrix3<f64>,
    scale: f64,
    /// (G^T G)^-1
    a: DMatrix<f64>,
}

impl FreeDatum {
    fn motion(&self, points: &[Vector3<f64>]) -> Motion {
        let centre =
            self.datum.iter().map(|p| points[*p]).sum::<Vector3<f64>>() / self.datum.len() as f64;
        let dims = motion_columns(&centre, &centre, self).ncols();
        let mut gtg = DMatrix::<f64>::zeros(dims, dims);
        let mut gtr = DMatrix::<f64>::zeros(dims, 1);
        for p in &self.datum {
            let g = motion_columns(&centre, &points[*p], self);
            gtg += g.transpose() * &g;
            gtr += g.transpose()
                * DMatrix::from_column_slice(3, 1, (self.approx[*p] - points[*p]).as_slice());
        }
        let a = gtg.try_inverse().expect("datum points span the motions");
        let xi = &a * gtr;
        let w = if self.levelled {
            Vector3::new(0.0, 0.0, xi[3])
        } else {
            Vector3::new(xi[3], xi[4], xi[5])
        };
        Motion {
            centre,
            t: Vector3::new(xi[0], xi[1], xi[2]),
            w,
            r: crate::conventions::rotation_from_vector(&w),
            scale: if self.scale_free {
                1.0 + xi[dims - 1]
            } else {
                1.0
            },
            a,
        }
    }
}

impl Motion {
    /// Applied exactly: translation, rotation (vector w), scale.
    fn apply(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.centre + self.scale * self.r * (x - self.centre) + self.t
    }
}

/// From the minimal datum to the inner constraints over the datum points
/// (minimum trace): the motion of the datum's symmetry group that brings the
/// datum points closest to their approximate coordinates is applied to the
/// network, and every covariance block goes through
/// `S = I - G (G^T W G)^-1 G^T W`, G the null-space motions, W the selection
/// of the datum points' coordinates.
fn s_transform(
    solver: &mut Solver<'_>,
    net: &Network,
    state: &mut State,
    free: &FreeDatum,
    point_cofactor: &mut [Matrix3<f64>],
    bar_cofactor: &mut [Matrix3<f64>],
) {
    let datum = &free.datum;
    let m = free.motion(&state.points);
    let (a, dims) = (&m.a, m.a.nrows());
    let motions = |x: &Vector3<f64>| motion_columns(&m.centre, x, free);
    let earth = solver.earth;
    for p in state.points.iter_mut() {
        *p = m.apply(p);
    }
    for pose in state.poses.iter_mut() {
        let rot = pose.rotation(&earth);
        pose.t = m.apply(&pose.t);
        pose.s *= m.scale;
        if pose.levelled {
            pose.kappa += m.w.z;
        } else {
            pose.r = m.r * rot;
        }
    }

    // Covariances: Y = Q W G by solves (one per motion), then per block.
    let n = solver.layout.n;
    let mut wg = vec![vec![0.0; n]; dims];
    for p in datum {
        let g = motions(&state.points[*p]);
        for (axis, &i) in solver.layout.point[*p].iter().enumerate() {
            if i != NONE {
                for m in 0..dims {
                    wg[m][i] = g[(axis, m)];
                }
            }
        }
    }
    let y: Vec<Vec<f64>> = wg
        .iter()
        .map(|col| {
            let mut v = col.clone();
            solver.normal.solve(&mut v);
            v
        })
        .collect();
    let mut gwy = DMatrix::<f64>::zeros(dims, dims);
    for m1 in 0..dims {
        for m2 in 0..dims {
            gwy[(m1, m2)] = wg[m1].iter().zip(&y[m2]).map(|(a, b)| a * b).sum();
        }
    }
    let middle = a * gwy * a.transpose();
    let y_of = |p: usize| -> DMatrix<f64> {
        // rows: the point's three coordinates; columns: motions
        DMatrix::from_fn(3, dims, |axis, m| {
            let i = solver.layout.point[p][axis];
            if i == NONE {
                0.0
            } else {
                y[m][i]
            }
        })
    };
    let transform_block = |qab: &Matrix3<f64>, pa: usize, pb: usize| -> Matrix3<f64> {
        let (ga, gb) = (motions(&state.points[pa]), motions(&state.points[pb]));
        let (ya, yb) = (y_of(pa), y_of(pb));
        let q = DMatrix::from_column_slice(3, 3, qab.as_slice());
        let out = &q - &ga * a * yb.transpose() - &ya * a.transpose() * gb.transpose()
            + &ga * &middle * gb.transpose();
        Matrix3::from_column_slice(out.as_slice())
    };
    for (p, q) in point_cofactor.iter_mut().enumerate() {
        *q = transform_block(q, p, p);
    }
    for (bar, cross) in net.scale_bars.iter().zip(bar_cofactor.iter_mut()) {
        *cross = transform_block(cross, bar.point_a, bar.point_b);
    }
}

#[cfg(test)]
mod tests {
    use super::Ellipsoid;
    use nalgebra::{Matrix3, Rotation3, Vector3};

    /// A covariance built from known axes and variances gives them back:
    /// semi-axes k sqrt(variance), largest first, and the axes up to sign,
    /// as a right-handed rotation.
    #[test]
    fn ellipsoid_recovers_its_axes() {
        let a = Rotation3::from_euler_angles(0.3, -0.7, 1.9).into_inner();
        let variances = Vector3::new(0.04, 9.0, 0.25);
        let cov = a * Matrix3::from_diagonal(&variances) * a.transpose();
        let e = Ellipsoid::of(&cov, 2.0);
        assert_eq!(
            e.semi_axes_mm.map(|v| (v * 1e12).round() / 1e12),
            [6.0, 1.0, 0.4]
        );
        for (k, j) in [(0, 1), (1, 2), (2, 0)] {
            let along = e.axes.column(k).dot(&a.column(j)).abs();
            assert!((along - 1.0).abs() < 1e-12, "axis {k}: {along}");
        }
        assert!((e.axes.determinant() - 1.0).abs() < 1e-12);
        let back = e.axes
            * Matrix3::from_diagonal(&Vector3::from(e.semi_axes_mm.map(|s| s * s / 4.0)))
            * e.axes.transpose();
        assert!((back - cov).norm() < 1e-12);
    }
}
