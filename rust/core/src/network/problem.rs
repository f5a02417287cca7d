//! The least-squares problem an adjustment solves, as tables: the start
//! (initial values from the readings alone, carried into the datum), the
//! coordinates the datum holds, and every scalar row with its value and
//! standard deviation. Another solver fed these tables solves the same
//! problem from the same start (bench/ceres compares Ceres Solver so).

use super::adjust::set_up;
use super::model::Component;
use super::result::RowKind;
use super::rows::rows;
use super::settings::Settings;
use super::types::Network;
use crate::table::{Record, Shape, Table};
use crate::{InputProblem, Result};

/// The tables `points` (start, held axes: 1), `stations` (start pose: `t`,
/// the rotation of `X = s R x + t` row by row, `kappa` of a levelled one) and
/// `rows` (kind `reading`: station, point and component hz/v/sd/x/y/z;
/// `bar`: its two points; `control`: point and axis x/y/z; value in rad or
/// mm, refraction applied; sigma likewise), and the record `earth`
/// (`radius_mm` of the sphere centred at (0, 0, -radius); 0: flat).
///
/// The tables carry readings of the points themselves in hz, v, sd, x, y,
/// z: a network with target heights, horizontal distances, stations set
/// up over points, direction sets after a station's first or control
/// points with a full covariance is refused (located).
pub fn problem(net: &Network, settings: &Settings) -> Result<Vec<Table>> {
    let raised = net
        .observations
        .iter()
        .enumerate()
        .filter(|(_, o)| o.target_height_mm != 0.0)
        .map(|(i, _)| ("observations", i, "target_height_mm"));
    let horizontal = (net.observations.iter().enumerate())
        .filter(|(_, o)| o.reading.value(Component::Hd).is_some())
        .map(|(i, _)| ("observations", i, "hd_mm"));
    let azimuths = (net.observations.iter().enumerate())
        .filter(|(_, o)| o.reading.value(Component::Az).is_some())
        .map(|(i, _)| ("observations", i, "az_deg"));
    let over = (net.stations.iter().enumerate())
        .filter(|(_, s)| s.over.is_some())
        .map(|(i, _)| ("stations", i, "point"));
    let unoriented = (net.stations.iter().enumerate())
        .filter(|(_, s)| !s.oriented)
        .map(|(i, _)| ("stations", i, "levelled"));
    let sets = (net.observations.iter().enumerate())
        .filter(|(_, o)| o.set > 0)
        .map(|(i, _)| ("observations", i, "set"));
    let correlated = (net.points.iter().enumerate())
        .filter(|(_, p)| p.control_whitening.is_some())
        .map(|(i, _)| ("points", i, "sigma_xy_mm2"));
    let unmodelled: Vec<InputProblem> = raised
        .chain(horizontal)
        .chain(azimuths)
        .chain((0..net.height_differences.len()).map(|i| ("height_differences", i, "dh_mm")))
        .chain(
            (0..net.coordinate_differences.len()).map(|i| ("coordinate_differences", i, "dx_mm")),
        )
        .chain(over)
        .chain(unoriented)
        .chain((0..net.angles.len()).map(|i| ("angles", i, "angle_deg")))
        .chain(
            (net.control_groups.iter().flat_map(|g| g.rows.clone()))
                .map(|i| ("control_covariances", i, "point_a")),
        )
        .chain(sets)
        .chain(correlated)
        .map(|(table, i, column)| {
            InputProblem::at(
                table,
                i,
                Some(column),
                "the problem tables (bench/ceres) do not model it",
            )
        })
        .collect();
    crate::Error::check(unmodelled)?;
    let rows = rows(net, settings)?;
    let (state, held) = set_up(net, settings)?;
    let earth = settings.earth;
    let mut points = Table::new("points", Shape::Rows);
    points
        .text("id", net.point_names.iter().cloned().map(Some).collect())
        .vectors(
            "xyz",
            "mm",
            3,
            state
                .points
                .iter()
                .flat_map(|x| x.iter().copied())
                .collect(),
        )
        .vectors(
            "held",
            "",
            3,
            held.fixed.iter().flat_map(|f| f.map(f64::from)).collect(),
        );
    let poses = &state.poses;
    let mut stations = Table::new("stations", Shape::Rows);
    stations
        .text("id", net.station_names.iter().cloned().map(Some).collect())
        .bool("levelled", poses.iter().map(|p| Some(p.levelled)).collect())
        .bool(
            "free_scale",
            poses.iter().map(|p| Some(p.free_scale)).collect(),
        )
        .vectors(
            "t",
            "mm",
            3,
            poses.iter().flat_map(|p| p.t.iter().copied()).collect(),
        )
        .vectors(
            "rotation",
            "",
            9,
            poses
                .iter()
                .flat_map(|p| {
                    p.rotation(&earth)
                        .transpose()
                        .iter()
                        .copied()
                        .collect::<Vec<_>>()
                })
                .collect(),
        )
        .number("kappa", "rad", poses.iter().map(|p| p.kappa).collect())
        .number("scale", "", poses.iter().map(|p| p.s).collect());
    let mut table = Table::new("rows", Shape::Rows);
    let (mut kind, mut a, mut b, mut what) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for row in &rows {
        let (k, i, j, w) = match row.kind {
            RowKind::Reading { obs, component } => {
                let o = &net.observations[obs];
                ("reading", o.station, o.point, component.as_str())
            }
            RowKind::Bar { bar } => {
                let bar = &net.scale_bars[bar];
                ("bar", bar.point_a, bar.point_b, "length")
            }
            RowKind::Control { point, axis } => ("control", point, point, ["x", "y", "z"][axis]),
            RowKind::HeightDifference { index } => {
                let d = &net.height_differences[index];
                ("height_difference", d.from, d.to, "dh")
            }
            RowKind::CoordinateDifference { .. }
            | RowKind::Angle { .. }
            | RowKind::ControlGroup { .. }
            | RowKind::Orientation { .. } => unreachable!("refused above"),
            RowKind::Centring { station, axis } => {
                let over = net.stations[station].over.expect("set up over a point");
                ("centring", station, over.point, ["x", "y", "z"][axis])
            }
        };
        kind.push(Some(k.to_string()));
        a.push(i as i64);
        b.push(j as i64);
        what.push(Some(w.to_string()));
    }
    table
        .text("kind", kind)
        .integer("a", a)
        .integer("b", b)
        .text("component", what)
        .number("value", "", rows.iter().map(|r| r.value).collect())
        .number("sigma", "", rows.iter().map(|r| r.sigma).collect());
    let mut sphere = Record::new("earth");
    sphere.number("radius_mm", "mm", earth.centre().map_or(0.0, |c| -c.z));
    Ok(vec![points, stations, table, sphere.table()])
}

/// The standard deviation the settings' weighting gives every component of
/// every reading and of every angle: the table `weights` (`observation`, its
/// row in the observations table, or in the angles table for `component`
/// angle; `component` hz, v, sd, hd, x, y, z or angle; `sigma` in rad or
/// mm), for writing the network where each observation states its own
/// (`metronet export gama`).
pub fn weights(net: &Network, settings: &Settings) -> Result<Table> {
    let (mut obs, mut component, mut sigma) = (Vec::new(), Vec::new(), Vec::new());
    for row in rows(net, settings)? {
        let (o, c) = match row.kind {
            RowKind::Reading {
                obs: o,
                component: c,
            } => (o, c.as_str()),
            RowKind::Angle { index } => (index, "angle"),
            _ => continue,
        };
        obs.push(o as i64);
        component.push(Some(c.to_string()));
        sigma.push(row.sigma);
    }
    let mut table = Table::new("weights", Shape::Rows);
    table
        .integer("observation", obs)
        .text("component", component)
        .number("sigma", "", sigma);
    Ok(table)
}
