//! Variance component estimation: how far each group of observations'
//! stated sigmas are off, one factor per instrument and component kind (hz,
//! v, sd, Cartesian), by Foerstner's iterated estimator (Foerstner 1979;
//! Koch 1999, sec. 3.6.3; as JAG3D iterates it):
//!
//! ```text
//! s2_g = v_g^T P_g v_g / r_g,        r_g = sum of the group's redundancy numbers
//! ```
//!
//! with the weights of the current adjustment; every group's sigmas are then
//! multiplied by `s_g` and the network adjusted again, until no factor
//! changes by more than [`SETTLED`] of its standard deviation (at most
//! [`MAX_ROUNDS`] adjustments; a group with little redundancy, whose factor
//! the data hardly determine, may drift towards 0 and leave the estimation
//! unsettled, which the results say). A group's `factor` is the product of
//! its `s_g`: what multiplies its stated sigmas. Groups with less than
//! [`MIN_REDUNDANCY`] of redundancy keep their sigmas and get no factor.
//! Scale bars and weighted control coordinates keep theirs.
//!
//! A factor's standard deviation and test come from Helmert's matrix of
//! the estimated groups, `H_gh = tr(E_g R E_h R)` with R the whitened
//! redundancy matrix `I - A N^-1 A^T P` and `E_g` the selector of group g's
//! rows (Koch 1999, sec. 3.6.2): at the estimate the variance factors have
//! the covariance `2 H^-1` (normal errors), so groups that see the same
//! points and trade variance get the wider spread they have (a group alone,
//! `H = r_g`, gives back `1 / sqrt(2 r_g)`). R is dense, so H is estimated by
//! Hutchinson's randomised trace (Koch and Kusche 2002, J Geod 76:259,
//! their Monte Carlo variance components): [`PROBES`] random sign vectors
//! z, each group's `R E_h z` from one solve with the factor, `H_gh` the
//! mean of `|E_g R E_h z|^2`, to about `sqrt(2 / (PROBES r_g))` of itself.
//! A factor's sd is `f sqrt((H^-1)_gg / 2)`; its test takes the estimated
//! variance factor `f^2` as chi-square of `r* = 1 / (H^-1)_gg` degrees of
//! freedom over r* (Satterthwaite's), two-sided at the confidence.

use super::adjust::{adjust_rows, solve};
use super::model::Component;
use super::result::{Adjustment, RowKind};
use super::rows::Row;
use super::settings::{Settings, VarianceComponents};
use super::solver::{Linearised, Solver, NONE};
use super::types::Network;
use crate::statistics::{chi_square_interval, sample_seed};
use crate::Result;
use nalgebra::DMatrix;
use rand::{rngs::StdRng, Rng, SeedableRng};
use std::collections::BTreeMap;

/// The estimation has settled when no factor changes by more than this
/// many of its standard deviations (as the solver's stopping rule).
pub const SETTLED: f64 = 1e-3;
/// Most adjustments the estimation takes.
pub const MAX_ROUNDS: usize = 50;
/// A group needs this much redundancy to be estimated.
pub const MIN_REDUNDANCY: f64 = 1.0;
/// Random probes of Helmert's matrix.
pub const PROBES: usize = 64;
/// The probes' seed: the same probes, so the same figures, every run.
const PROBE_SEED: u64 = 0x0048_656C_6D65_7274; // "Helmert"

/// One group's variance component.
#[derive(Clone, Debug, PartialEq)]
pub struct VarianceComponent {
    pub instrument: usize,
    /// "hz", "v", "sd" or "xyz" (the Cartesian components).
    pub component: &'static str,
    /// What multiplies the group's stated sigmas (NaN: not estimated).
    pub factor: f64,
    /// The factor's standard deviation (NaN: not estimated).
    pub sd: f64,
    /// Whether the factor is 1 within the test's interval (None: not estimated).
    pub passed: Option<bool>,
    /// The group's share of the redundancy, sum of its redundancy numbers.
    pub redundancy: f64,
    pub rows: usize,
}

/// The estimation's outcome, which the adjustment carries.
#[derive(Clone, Debug, Default)]
pub struct VarianceEstimation {
    pub components: Vec<VarianceComponent>,
    pub rounds: usize,
    pub converged: bool,
    /// Whether the results are those of the reweighted adjustment.
    pub applied: bool,
}

/// A reading row's group: its station's instrument and its component kind.
fn group(net: &Network, kind: RowKind) -> Option<(usize, &'static str)> {
    let RowKind::Reading { obs, component } = kind else {
        return None;
    };
    let instrument = net.stations[net.observations[obs].station].instrument;
    Some((
        instrument,
        match component {
            Component::Hz => "hz",
            Component::Az => "az",
            Component::V => "v",
            Component::Sd => "sd",
            Component::Hd => "hd",
            Component::X | Component::Y | Component::Z => "xyz",
        },
    ))
}

/// Adjust with variance component estimation (`settings.variance_components`
/// estimate or apply).
pub(super) fn estimate(net: &Network, settings: &Settings, all: Vec<Row>) -> Result<Adjustment> {
    let groups: Vec<Option<(usize, &'static str)>> =
        all.iter().map(|r| group(net, r.kind)).collect();
    let mut factor: BTreeMap<(usize, &'static str), f64> =
        groups.iter().flatten().map(|g| (*g, 1.0)).collect();
    let mut first: Option<Adjustment> = None;
    for round in 1..=MAX_ROUNDS {
        let adj = adjust_rows(net, settings, weighted(&all, &groups, &factor))?;
        // Per group: v^T P v and the redundancy, at the current weights.
        let mut sums: BTreeMap<(usize, &'static str), (f64, f64, usize)> = BTreeMap::new();
        for (r, g) in adj.rows.iter().zip(&groups) {
            if let Some(g) = g {
                let e = sums.entry(*g).or_default();
                e.0 += (r.residual / r.sigma).powi(2);
                e.1 += r.redundancy;
                e.2 += 1;
            }
        }
        // How far each factor moves, in its own standard deviations
        // (1 / sqrt(2 r) of it).
        let mut change: f64 = 0.0;
        for (g, (vpv, r, _)) in &sums {
            if *r >= MIN_REDUNDANCY {
                let s = (vpv / r).sqrt();
                change = change.max((s - 1.0).abs() * (2.0 * r).sqrt());
                *factor.get_mut(g).expect("a group") *= s;
            }
        }
        let settled = change < SETTLED;
        if settled || round == MAX_ROUNDS {
            let estimated: Vec<(usize, &'static str)> = (sums.iter())
                .filter(|(_, s)| s.1 >= MIN_REDUNDANCY)
                .map(|(g, _)| *g)
                .collect();
            let tests = tested(net, settings, &all, &groups, &factor, &estimated)?;
            let components = sums
                .iter()
                .map(|(&(instrument, component), &(_, r, rows))| {
                    let f = factor[&(instrument, component)];
                    let test = (estimated.iter())
                        .position(|g| *g == (instrument, component))
                        .map(|e| tests[e]);
                    VarianceComponent {
                        instrument,
                        component,
                        factor: test.map_or(f64::NAN, |_| f),
                        sd: test.map_or(f64::NAN, |t| f * t.0),
                        passed: test.map(|t| t.1),
                        redundancy: r,
                        rows,
                    }
                })
                .collect();
            let applied = settings.variance_components == VarianceComponents::Apply;
            let mut out = if applied {
                adj
            } else {
                first.take().unwrap_or(adj)
            };
            out.variance = Some(VarianceEstimation {
                components,
                rounds: round,
                converged: settled,
                applied,
            });
            return Ok(out);
        }
        if first.is_none() && settings.variance_components != VarianceComponents::Apply {
            first = Some(adj);
        }
    }
    unreachable!("MAX_ROUNDS >= 1")
}

/// The rows with each group's sigmas multiplied by its factor.
fn weighted(
    all: &[Row],
    groups: &[Option<(usize, &'static str)>],
    factor: &BTreeMap<(usize, &'static str), f64>,
) -> Vec<Row> {
    (all.iter().zip(groups))
        .map(|(r, g)| Row {
            sigma: r.sigma * g.map_or(1.0, |g| factor[&g]),
            ..r.clone()
        })
        .collect()
}

/// Each estimated group's factor's relative standard deviation and whether
/// its test passed, from Helmert's matrix at the estimated weights (one
/// more solve, whose factor the probes use).
fn tested(
    net: &Network,
    settings: &Settings,
    all: &[Row],
    groups: &[Option<(usize, &'static str)>],
    factor: &BTreeMap<(usize, &'static str), f64>,
    estimated: &[(usize, &'static str)],
) -> Result<Vec<(f64, bool)>> {
    let of_row: Vec<Option<usize>> = (groups.iter())
        .map(|g| g.and_then(|g| estimated.iter().position(|e| *e == g)))
        .collect();
    let solved = solve(net, settings, weighted(all, groups, factor))?;
    let inverse = helmert(&solved.solver, &solved.lin, &of_row, estimated.len()).try_inverse();
    Ok((0..estimated.len())
        .map(|e| {
            let f = factor[&estimated[e]];
            match inverse.as_ref().map(|i| i[(e, e)]).filter(|v| *v > 0.0) {
                Some(q) => {
                    let dof = 1.0 / q;
                    let (lower, upper) = chi_square_interval(dof, settings.confidence);
                    ((q / 2.0).sqrt(), (lower..=upper).contains(&(f * f * dof)))
                }
                // Groups the data cannot tell apart: no figure.
                None => (f64::NAN, false),
            }
        })
        .collect())
}

/// Helmert's matrix `H_gh = tr(E_g R E_h R)` of groups 0..count (`group`:
/// each row's, None for rows in none) by Hutchinson's randomised trace
/// over [`PROBES`] sign vectors, with the factor of the solver's normal
/// matrix; the probes spread over the solver's threads, summed in order.
pub(super) fn helmert(
    solver: &Solver<'_>,
    lin: &Linearised,
    group: &[Option<usize>],
    count: usize,
) -> DMatrix<f64> {
    let n = solver.layout.n;
    let parts = crate::parallel::indexed(PROBES, solver.threads, |k| {
        let mut rng = StdRng::seed_from_u64(sample_seed(PROBE_SEED, k as u64));
        let z: Vec<f64> = (0..solver.rows.len())
            .map(|_| if rng.random::<bool>() { 1.0 } else { -1.0 })
            .collect();
        let mut h = DMatrix::zeros(count, count);
        let mut x = vec![0.0; n];
        for of in 0..count {
            // x = N^-1 A_h^T z_h, A the whitened Jacobian.
            x.fill(0.0);
            for b in &solver.blocks {
                for r in b.rows.clone().filter(|r| group[*r] == Some(of)) {
                    let w = z[r] / solver.rows[r].sigma;
                    for (i, j) in b.idx[..b.k].iter().zip(lin.row(b, r)) {
                        if *i != NONE {
                            x[*i] += j * w;
                        }
                    }
                }
            }
            solver.normal.solve_shared(&mut x);
            // (R E_h z)_r = [r in h] z_r - a_r x.
            for b in &solver.blocks {
                for r in b.rows.clone() {
                    if let Some(g) = group[r] {
                        let ax: f64 = (b.idx[..b.k].iter().zip(lin.row(b, r)))
                            .filter(|(i, _)| **i != NONE)
                            .map(|(i, j)| j * x[*i])
                            .sum::<f64>()
                            / solver.rows[r].sigma;
                        let y = if g == of { z[r] } else { 0.0 } - ax;
                        h[(g, of)] += y * y;
                    }
                }
            }
        }
        h
    });
    let sum = parts
        .into_iter()
        .fold(DMatrix::zeros(count, count), |a, b| a + b);
    // H is symmetric; its two estimates of each pair averaged.
    (&sum + sum.transpose()) / (2.0 * PROBES as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::rows::rows;
    use crate::network::settings::Datum;
    use crate::network::simulate::RocketSled;

    /// Helmert's matrix by the probes against the dense computation on a
    /// short track: R = I - A N^-1 A^T from the whitened Jacobian, H_gh the
    /// sum of R_ij^2 over group g's rows i and group h's rows j. The
    /// probes' error is about sqrt(2 / (PROBES r)) of an entry: within 15 %
    /// on the diagonal, and off it within 15 % of the diagonals' geometric
    /// mean.
    #[test]
    fn helmert_matrix_by_probes_matches_the_dense_one() {
        let sim = RocketSled {
            markers: 40,
            ..Default::default()
        }
        .simulate();
        let net = sim.network;
        let settings = Settings {
            datum: Datum::Track {
                first: Some(0),
                last: Some(39),
            },
            ..Default::default()
        };
        let all = rows(&net, &settings).unwrap();
        let kinds: Vec<Option<(usize, &str)>> = all.iter().map(|r| group(&net, r.kind)).collect();
        let mut names: Vec<(usize, &str)> = kinds.iter().flatten().copied().collect();
        names.sort();
        names.dedup();
        let of_row: Vec<Option<usize>> = (kinds.iter())
            .map(|g| g.and_then(|g| names.iter().position(|e| *e == g)))
            .collect();
        let solved = solve(&net, &settings, all).unwrap();
        let (solver, lin) = (&solved.solver, &solved.lin);
        let probed = helmert(solver, lin, &of_row, names.len());

        let (m, n) = (solver.rows.len(), solver.layout.n);
        let mut a = DMatrix::<f64>::zeros(m, n);
        for b in &solver.blocks {
            for r in b.rows.clone() {
                for (i, j) in b.idx[..b.k].iter().zip(lin.row(b, r)) {
                    if *i != NONE {
                        a[(r, *i)] += j / solver.rows[r].sigma;
                    }
                }
            }
        }
        let q = (a.transpose() * &a).try_inverse().unwrap();
        let r = DMatrix::<f64>::identity(m, m) - &a * q * a.transpose();
        let mut exact = DMatrix::<f64>::zeros(names.len(), names.len());
        for i in 0..m {
            for j in 0..m {
                if let (Some(g), Some(h)) = (of_row[i], of_row[j]) {
                    exact[(g, h)] += r[(i, j)].powi(2);
                }
            }
        }
        assert!(names.len() >= 4, "{names:?}");
        for g in 0..names.len() {
            for h in 0..names.len() {
                let scale = (exact[(g, g)] * exact[(h, h)]).sqrt();
                let off = (probed[(g, h)] - exact[(g, h)]).abs() / scale;
                assert!(
                    off < 0.15,
                    "{:?} {:?}: {} against {}",
                    names[g],
                    names[h],
                    probed[(g, h)],
                    exact[(g, h)]
                );
            }
        }
        // Every row is in a group here, so each row of H sums to the
        // group's redundancy (R is idempotent): exactly, and by the probes.
        assert!(of_row.iter().all(Option::is_some));
        for (g, name) in names.iter().enumerate() {
            let r_g: f64 = (0..m)
                .filter(|i| of_row[*i] == Some(g))
                .map(|i| r[(i, i)])
                .sum();
            assert!((exact.row(g).sum() - r_g).abs() < 1e-9 * m as f64);
            assert!((probed.row(g).sum() - r_g).abs() < 0.15 * r_g, "{name:?}");
        }
    }
}
