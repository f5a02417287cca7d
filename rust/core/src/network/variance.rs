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
//! Not given (yet): a factor's standard deviation and test. Of a group
//! alone they would be `factor / sqrt(2 r_g)` and the chi-square of r_g
//! degrees of freedom, but groups that see the same points trade variance
//! (Helmert's matrix H, `H_gh = tr(R_gh R_hg)`, needs the residuals'
//! cofactors between observations, which the selected inverse does not
//! hold): on simulated surveys the factors spread 1.3-1.5 times that, and
//! such a test would fail correct sigmas 17 % of the time at 95 %.

use super::adjust::adjust_rows;
use super::model::Component;
use super::result::{Adjustment, RowKind};
use super::rows::Row;
use super::settings::{Settings, VarianceComponents};
use super::types::Network;
use crate::Result;
use std::collections::BTreeMap;

/// The estimation has settled when no factor changes by more than this
/// many of its standard deviations (as the solver's stopping rule).
pub const SETTLED: f64 = 1e-3;
/// Most adjustments the estimation takes.
pub const MAX_ROUNDS: usize = 50;
/// A group needs this much redundancy to be estimated.
pub const MIN_REDUNDANCY: f64 = 1.0;

/// One group's variance component.
#[derive(Clone, Debug, PartialEq)]
pub struct VarianceComponent {
    pub instrument: usize,
    /// "hz", "v", "sd" or "xyz" (the Cartesian components).
    pub component: &'static str,
    /// What multiplies the group's stated sigmas (NaN: not estimated).
    pub factor: f64,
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
        let rows: Vec<Row> = all
            .iter()
            .zip(&groups)
            .map(|(r, g)| Row {
                sigma: r.sigma * g.map_or(1.0, |g| factor[&g]),
                ..r.clone()
            })
            .collect();
        let adj = adjust_rows(net, settings, rows)?;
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
            let components = sums
                .iter()
                .map(|(&(instrument, component), &(_, r, rows))| {
                    let estimated = r >= MIN_REDUNDANCY;
                    let f = factor[&(instrument, component)];
                    VarianceComponent {
                        instrument,
                        component,
                        factor: if estimated { f } else { f64::NAN },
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
