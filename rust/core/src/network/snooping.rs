//! Baarda's data snooping of a network: after each adjustment the
//! observation component with the largest normalised residual |w| is
//! rejected if |w| exceeds the two-sided critical value of the standard
//! normal distribution at the significance, and the network is adjusted
//! again, one component at a time. Only components that something checks
//! are tested (those with a minimal detectable bias).

use super::adjust::adjust_rows;
use super::result::{Adjustment, RejectedRow};
use super::rows::Row;
use super::settings::Settings;
use super::types::Network;
use crate::snooping::{Rejection, Snooping};
use crate::Result;

pub(super) fn snoop(
    net: &Network,
    settings: &Settings,
    all: Vec<Row>,
    snooping: Snooping,
) -> Result<Adjustment> {
    // The settings' significance (the summary's critical_w, the MDBs').
    let critical = settings.critical_w();
    let mut rejected: Vec<Rejection<RejectedRow>> = Vec::new();
    loop {
        let active: Vec<Row> = all
            .iter()
            .filter(|r| !rejected.iter().any(|x| x.subject.kind == r.kind))
            .cloned()
            .collect();
        let mut adj = adjust_rows(net, settings, active)?;
        // Removing an observation with next to no redundancy takes away what
        // alone determines its point in some direction: only rows with an
        // MDB are tested.
        let worst = adj
            .rows
            .iter()
            .filter(|r| r.mdb.is_some())
            .filter_map(|r| r.w.map(|w| (w, r)))
            .max_by(|a, b| a.0.abs().total_cmp(&b.0.abs()));
        match worst {
            Some((w, r)) if w.abs() > critical && rejected.len() < snooping.max_rejections => {
                rejected.push(Rejection {
                    subject: RejectedRow {
                        kind: r.kind,
                        residual: r.residual,
                    },
                    statistic: w,
                    critical,
                    round: rejected.len() + 1,
                });
            }
            _ => {
                adj.rejected = rejected;
                return Ok(adj);
            }
        }
    }
}
