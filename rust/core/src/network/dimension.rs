//! Plan and height networks (GNU Gama's and STAR*NET's 2-D and 1-D
//! networks), the earth model flat. A plan network (`dimension = 2d`): x and
//! y from directions and horizontal distances in a plane; heights take no
//! part: every point's z is held at 0 and a station over a point stands on
//! it, so nothing the network reads may depend on a height. A height
//! network (`dimension = 1d`, levelling): heights from height differences
//! and control known in height; x and y take no part. What would need the
//! coordinates left out is refused here, located.

use super::settings::Dimension;
use super::types::{Network, Reading};
use crate::error::InputProblem;

/// Why the network cannot be adjusted in `dimension`, every row that says so.
pub(super) fn problems(net: &Network, dimension: Dimension) -> Vec<InputProblem> {
    match dimension {
        Dimension::Three => Vec::new(),
        Dimension::Plan => plan_problems(net),
        Dimension::Height => height_problems(net),
    }
}

/// Every row of the `tables` (name, rows) refused, and every control point
/// with a covariance between its axes: neither is taken in plan or in
/// height alone (`why`).
fn refused(net: &Network, why: &str, tables: &[(&str, usize)]) -> Vec<InputProblem> {
    let mut out = Vec::new();
    for (table, rows) in tables {
        out.extend((0..*rows).map(|i| {
            InputProblem::at(
                table,
                i,
                None,
                format!("{why}: no {}", table.replace('_', " ")),
            )
        }));
    }
    for (i, p) in net.points.iter().enumerate() {
        if p.control_whitening.is_some() {
            out.push(InputProblem::at(
                "points",
                i,
                Some("sigma_xy_mm2"),
                format!("{why}: a control point's covariances between axes are not taken"),
            ));
        }
    }
    for i in net.control_groups.iter().flat_map(|g| g.rows.clone()) {
        out.push(InputProblem::at(
            "control_covariances",
            i,
            None,
            format!("{why}: covariances between control points are not taken"),
        ));
    }
    out
}

/// Why the network cannot be adjusted as a height network.
fn height_problems(net: &Network) -> Vec<InputProblem> {
    const WHY: &str = "a height network (dimension = 1d) adjusts heights from height differences";
    let mut out = refused(
        net,
        WHY,
        &[
            ("stations", net.stations.len()),
            ("observations", net.observations.len()),
            ("coordinate_differences", net.coordinate_differences.len()),
            ("scale_bars", net.scale_bars.len()),
        ],
    );
    for (i, p) in net.points.iter().enumerate() {
        if (p.control[0].is_some() || p.control[1].is_some()) && p.control[2].is_none() {
            out.push(InputProblem::at(
                "points",
                i,
                Some("sigma_x_mm"),
                format!("{WHY}: a point known in plan only holds nothing (give sigma_z_mm)"),
            ));
        }
    }
    out
}

/// Why the network cannot be adjusted in plan.
fn plan_problems(net: &Network) -> Vec<InputProblem> {
    const WHY: &str = "a plan network (dimension = 2d) adjusts no heights";
    let mut out = Vec::new();
    for (i, s) in net.stations.iter().enumerate() {
        if !s.levelled {
            out.push(InputProblem::at(
                "stations",
                i,
                Some("levelled"),
                format!("{WHY}: its stations are levelled"),
            ));
        }
        match s.over {
            None => out.push(InputProblem::at(
                "stations",
                i,
                Some("point"),
                format!("{WHY}: a station stands over a point (its height is that point's)"),
            )),
            Some(over) if over.height_mm != 0.0 => out.push(InputProblem::at(
                "stations",
                i,
                Some("instrument_height_mm"),
                format!("{WHY}: no instrument height"),
            )),
            Some(_) => {}
        }
    }
    for (i, o) in net.observations.iter().enumerate() {
        let mut refuse = |column: Option<&str>, what: &str| {
            out.push(InputProblem::at(
                "observations",
                i,
                column,
                format!(
                    "{WHY}: it takes directions (hz) and horizontal distances (hd_mm), not {what}"
                ),
            ))
        };
        match &o.reading {
            Reading::Cartesian { .. } => refuse(None, "Cartesian readings"),
            Reading::Spherical { v_rad, sd_mm, .. } => {
                if v_rad.is_some() {
                    refuse(None, "zenith angles");
                }
                if sd_mm.is_some() {
                    refuse(Some("sd_mm"), "slope distances");
                }
            }
        }
        if o.target_height_mm != 0.0 {
            refuse(Some("target_height_mm"), "target heights");
        }
    }
    out.extend(refused(
        net,
        WHY,
        &[
            ("height_differences", net.height_differences.len()),
            ("coordinate_differences", net.coordinate_differences.len()),
            ("scale_bars", net.scale_bars.len()),
        ],
    ));
    for (i, p) in net.points.iter().enumerate() {
        // sigma_mm gives all three axes one sigma: in plan, x and y's.
        let same_as_plan = p.control[..2]
            .iter()
            .all(|k| k.map(|k| k.sigma_mm) == p.control[2].map(|k| k.sigma_mm));
        if p.control[2].is_some() && !same_as_plan {
            out.push(InputProblem::at(
                "points",
                i,
                Some("sigma_z_mm"),
                format!("{WHY}: a point is known in plan (sigma_mm, or sigma_x_mm and sigma_y_mm)"),
            ));
        }
    }
    out
}
