//! One adjustment, from the readings to the results: initial values from
//! the readings alone (`initial.rs`), the datum (`datum.rs`), the sparse
//! Levenberg-Marquardt solve (`solver.rs`), the covariance blocks by
//! selected inversion (`selinv.rs`), the quality figures (`quality.rs`),
//! Monte Carlo if asked for, and the free datum's S-transformation. Data
//! snooping (`snooping.rs`) and robust estimation (`robust.rs`) repeat it.

use super::datum::{self, Projection, Subject, Unknowns};
use super::initial;
use super::monte_carlo::{self, Sampler};
use super::quality;
use super::result::{Adjustment, Ellipsoid, StationResult};
use super::robust::robust_adjust;
use super::rows::{rows, Row};
use super::settings::{CovarianceKind, Settings, VarianceComponents};
use super::snooping::snoop;
use super::solver::{Iterated, Layout, Solver, State, NONE};
use super::types::*;
use super::variance;
use crate::{Error, Result};
use nalgebra::{DMatrix, Matrix3};

/// Adjust the network: least squares, or with `settings.snooping` data
/// snooping, or with `settings.robust` robust estimation.
pub fn adjust(net: &Network, settings: &Settings) -> Result<Adjustment> {
    // (Settings::from_values refuses these, located; settings made in code too)
    if let (false, Some((needs, why))) = (
        settings.reliability,
        settings.needing_reliability().first().copied(),
    ) {
        return Err(Error::ConflictingOptions {
            options: [needs, "reliability"],
            reason: format!(
                "{why}, which reliability = false (or covariance = none) does not compute"
            ),
        });
    }
    let all = rows(net, settings)?;
    if settings.variance_components != VarianceComponents::None {
        if let Some(other) = [
            settings.snooping.map(|_| "snooping"),
            settings.robust.map(|_| "robust"),
        ]
        .into_iter()
        .flatten()
        .next()
        {
            return Err(Error::ConflictingOptions {
                options: ["variance_components", other],
                reason: "variance component estimation reweights groups of observations by least \
                         squares; estimate the components first, then handle blunders with them applied"
                    .into(),
            });
        }
        return variance::estimate(net, settings, all);
    }
    match (settings.snooping, settings.robust) {
        (Some(_), Some(_)) => Err(Error::ConflictingOptions {
            options: ["snooping", "robust"],
            reason:
                "data snooping and robust estimation are two ways to handle blunders; choose one"
                    .into(),
        }),
        (Some(snooping), None) => snoop(net, settings, all, snooping),
        (None, Some(robust)) => robust_adjust(net, settings, all, robust),
        (None, None) => adjust_rows(net, settings, all),
    }
}

/// A least-squares solution: the solver (its normal matrix at the
/// solution, checked for a datum defect), the state, the linearisation
/// there, the weighted sum of squares, the solver's report and the datum.
pub(super) struct Solved<'a> {
    pub solver: Solver<'a>,
    pub state: State,
    pub lin: super::solver::Linearised,
    pub cost: f64,
    pub report: crate::solve::SolveReport,
    pub held: datum::Held,
}

/// The start: initial values from the readings alone, carried into the
/// datum's frame, and the coordinates the datum holds.
pub(super) fn set_up(net: &Network, settings: &Settings) -> Result<(State, datum::Held)> {
    let earth = settings.earth;
    let start = initial::chain(net, &earth)?;
    let mut state = State {
        points: start.points,
        poses: start.poses,
    };
    let held = datum::hold(net, &settings.datum, &earth, settings.dimension, &mut state)?;
    Ok((state, held))
}

/// Solve these rows by least squares, from the readings alone.
pub(super) fn solve<'a>(
    net: &'a Network,
    settings: &Settings,
    rows: Vec<Row>,
) -> Result<Solved<'a>> {
    let earth = settings.earth;
    let (state, held) = set_up(net, settings)?;
    let layout = Layout::new(&held.fixed, &state.poses);
    let mut solver = Solver::new(net, earth, rows, layout, &state.poses);
    solver.threads = super::monte_carlo::threads();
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
    let Iterated {
        state,
        lin,
        cost,
        values,
        report,
        converged_factor,
    } = solver.iterate(start, settings.max_iterations, settings.tolerance, true)?;
    solver.assembled();

    // Covariance: the undamped normal matrix at the solution.
    solver.check_defect(&values, &state, &lin, converged_factor)?;
    Ok(Solved {
        solver,
        state,
        lin,
        cost,
        report,
        held,
    })
}

/// One least-squares adjustment of these rows.
pub(super) fn adjust_rows(
    net: &Network,
    settings: &Settings,
    rows: Vec<Row>,
) -> Result<Adjustment> {
    let earth = settings.earth;
    let Solved {
        mut solver,
        mut state,
        lin,
        cost,
        report,
        held,
    } = solve(net, settings, rows)?;
    let n = solver.layout.n;
    let nrows = solver.rows.len();
    let covariance = settings.covariance != CovarianceKind::None;
    // A free datum's projection solves with the factor: before the
    // inversion spends it.
    let motion = held.free.as_ref().map(|free| free.motion(&state.points));
    let free = (held
        .free
        .as_ref()
        .zip(motion.as_ref())
        .filter(|_| covariance))
    .map(|(free, motion)| {
        (
            motion,
            Projection::new(&mut solver, free, motion, &state.points),
        )
    });
    // The cofactors of the unknowns on the normal matrix's pattern, by
    // selected inversion; with covariance = none, none (NaN).
    let inverse = covariance.then(|| solver.normal.invert());
    let z = inverse.map(|values| solver.normal.inverse(values));
    let dof = nrows - n;
    let sigma0 = (cost / dof as f64).sqrt();
    let variance = match settings.covariance {
        CovarianceKind::APriori => 1.0,
        _ => sigma0 * sigma0,
    };
    let q = |a: usize, b: usize| -> f64 {
        match &z {
            None => f64::NAN,
            Some(_) if a == NONE || b == NONE => 0.0,
            Some(z) => z.get(a, b).expect("block on the pattern"),
        }
    };
    let results = if settings.reliability {
        quality::row_results(net, &solver, &lin, &q, settings.reliability_delta0())
    } else {
        quality::residuals(&solver, &lin)
    };

    // The unknowns whose covariance blocks the results carry: points (made
    // when needed: one each would be held through the projection),
    // stations (all their parameters), and each scale bar's two ends.
    let point_unknowns =
        |p: usize| Unknowns::new(&solver.layout.point[p], Subject::Point(state.points[p]));
    let stations: Vec<Unknowns> = state
        .poses
        .iter()
        .enumerate()
        .map(|(s, pose)| {
            let first = solver.layout.station[s];
            let idx: Vec<usize> = (first..first + pose.unknowns()).collect();
            Unknowns::new(&idx, Subject::Station(pose.clone()))
        })
        .collect();
    let mut point_cofactor: Vec<Matrix3<f64>> = solver
        .layout
        .point
        .iter()
        .map(|idx| quality::block(&q, idx, idx))
        .collect();
    let mut station_cofactor: Vec<DMatrix<f64>> = stations
        .iter()
        .map(|u| quality::dense_block(&q, u.idx()))
        .collect();
    let mut bar_cofactor: Vec<Matrix3<f64>> = net
        .scale_bars
        .iter()
        .map(|b| {
            let layout = &solver.layout.point;
            quality::block(&q, &layout[b.point_a], &layout[b.point_b])
        })
        .collect();
    if !covariance {
        // None computed: NaN, a held coordinate's too.
        point_cofactor.fill(Matrix3::repeat(f64::NAN));
        bar_cofactor.fill(Matrix3::repeat(f64::NAN));
        station_cofactor.iter_mut().for_each(|c| c.fill(f64::NAN));
    }

    let monte_carlo_covariance = settings.monte_carlo.map(|mc| {
        let sampler = Sampler::new(
            &solver,
            &state,
            &lin,
            &held.fixed,
            held.free.as_ref(),
            settings,
        );
        sampler.covariance(net, mc, monte_carlo::threads())
    });
    if let Some((motion, projection)) = &free {
        // In the minimal datum's frame, then every block and the network
        // carried by the motion to the inner constraints.
        let project = |q: &DMatrix<f64>, a: &Unknowns, b: &Unknowns| {
            motion.carry(&projection.block(q, a, b), a, b)
        };
        let project3 = |q: &Matrix3<f64>, a: &Unknowns, b: &Unknowns| {
            Matrix3::from_column_slice(
                project(&DMatrix::from_column_slice(3, 3, q.as_slice()), a, b).as_slice(),
            )
        };
        for (p, q) in point_cofactor.iter_mut().enumerate() {
            let u = point_unknowns(p);
            *q = project3(q, &u, &u);
        }
        for (q, u) in station_cofactor.iter_mut().zip(&stations) {
            *q = project(q, u, u);
        }
        for (q, b) in bar_cofactor.iter_mut().zip(&net.scale_bars) {
            *q = project3(q, &point_unknowns(b.point_a), &point_unknowns(b.point_b));
        }
    }
    if let Some(motion) = &motion {
        motion.move_state(&mut state, &earth);
    }

    let bars = quality::bars(net, &state.points, &point_cofactor, &bar_cofactor, variance);
    let point_covariance: Vec<Matrix3<f64>> = point_cofactor.iter().map(|q| q * variance).collect();
    let point_ellipsoids = match covariance {
        true => quality::ellipsoids(&point_covariance, settings.confidence),
        false => vec![Ellipsoid::none(); point_covariance.len()],
    };
    let heights = match earth {
        EarthModel::Sphere { .. } => Some(
            state
                .points
                .iter()
                .map(|x| earth.height_mm(x).expect("sphere"))
                .collect(),
        ),
        EarthModel::Flat => None,
    };
    let stations = state
        .poses
        .iter()
        .map(|p| StationResult {
            t: p.t,
            rotation: p.rotation(&earth),
            kappa: p.levelled.then_some(p.kappa),
            scale: p.s,
            sets: p.sets.clone(),
        })
        .collect();
    Ok(Adjustment {
        stations,
        points: state.points,
        point_covariance,
        point_ellipsoids,
        heights,
        station_covariance: station_cofactor.into_iter().map(|q| q * variance).collect(),
        rows: results,
        bars,
        sigma0,
        dof,
        global_test: crate::statistics::global_test(cost, dof, settings.confidence),
        report,
        unknowns: n,
        normal_nonzeros: solver.normal.nnz(),
        rejected: Vec::new(),
        robust_rounds: None,
        robust_converged: false,
        monte_carlo_covariance,
        variance: None,
        pre_analysis: false,
        covariance,
        reliability: settings.reliability,
    })
}
