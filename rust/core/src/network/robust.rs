//! Robust estimation by iteratively reweighted least squares: after each
//! adjustment every observation's weight is multiplied by f(u)
//! ([`Robust::factor`]), u its normalised residual v / (sigma sqrt(r)) with
//! its stated sigma and its redundancy number r in the least-squares
//! adjustment, and the network adjusted again, until the weights or the
//! points settle or `max_rounds` adjustments. Observations with r < 0.1 keep
//! their weight (taking weight from what little else checks lets its point
//! drift), and the Danish method starts from Huber's weights.

use super::adjust::adjust_rows;
use super::result::{Adjustment, RowKind};
use super::rows::Row;
use super::settings::{Robust, RobustKind, Settings};
use super::types::Network;
use crate::Result;
use nalgebra::Vector3;
use std::collections::HashMap;

/// The least-squares redundancy below which robust estimation leaves an
/// observation's weight alone.
pub const ROBUST_MIN_REDUNDANCY: f64 = 0.1;

/// Robust estimation has settled when no point moves by more than this
/// many of its standard deviations from one adjustment to the next.
pub const ROBUST_SETTLED_SD: f64 = 0.01;

/// Robust estimation by iteratively reweighted least squares ([`Robust`]).
pub(super) fn robust_adjust(
    net: &Network,
    settings: &Settings,
    all: Vec<Row>,
    robust: Robust,
) -> Result<Adjustment> {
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
