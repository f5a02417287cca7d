//! An adjustment's results as tables of named columns in the data model's
//! units (docs/datamodel.md: mm, arc seconds, the ids of the document):
//! `summary`, `points`, `stations`, `observations`, `scale_bars`, and as
//! the run asks `rejected`, `downweighted`, `unchecked` and `solver`. The
//! JSON and workbook writers take them as they are.

use super::model::Component;
use super::result::{Adjustment, RowKind};
use super::settings::{CovarianceKind, Dimension, Settings};
use super::types::*;
use super::variance::VarianceEstimation;
use crate::conventions::{fixed_xyz, fixed_xyz_rates, ARCSEC, DEG};
use crate::table::{Record, Shape, Table};
use nalgebra::{DMatrix, Dim, Matrix, RawStorage, Vector3};

/// The components a network's readings have, in the order results list them.
fn components(adj: &Adjustment) -> Vec<Component> {
    let mut seen = [false; Component::ALL.len()];
    for r in &adj.rows {
        if let RowKind::Reading { component, .. } = r.kind {
            seen[Component::ALL
                .iter()
                .position(|c| *c == component)
                .expect("a component")] = true;
        }
    }
    Component::ALL
        .iter()
        .zip(seen)
        .filter_map(|(c, s)| s.then_some(*c))
        .collect()
}

/// The names of the result tables of `adj` (an adjustment with
/// `settings`), in the order results list them.
pub fn names(net: &Network, settings: &Settings, adj: &Adjustment) -> Vec<&'static str> {
    let mut out = vec![
        "summary",
        "points",
        "stations",
        "observations",
        "scale_bars",
    ];
    if net.stations.iter().any(|s| s.offsets() > 0) {
        out.insert(3, "sets");
    }
    if !net.height_differences.is_empty() {
        out.push("height_differences");
    }
    if !net.coordinate_differences.is_empty() {
        out.push("coordinate_differences");
    }
    if !net.angles.is_empty() {
        out.push("angles");
    }
    if settings.snooping.is_some() && !adj.pre_analysis {
        out.push("rejected");
    }
    if settings.robust.is_some() {
        out.push("downweighted");
    }
    if adj.variance.is_some() {
        out.push("variance_components");
    }
    if adj.reliability {
        out.push("unchecked");
    }
    if !adj.pre_analysis {
        out.push("solver");
    }
    out
}

/// The columns of result table `table` that come from the covariance:
/// left out with covariance = none.
fn of_covariance(table: &str, column: &str) -> bool {
    let columns: &[&str] = match table {
        "points" => &[
            "sx_mm",
            "sy_mm",
            "sz_mm",
            "sxy_mm2",
            "sxz_mm2",
            "syz_mm2",
            "ellipsoid_mm",
            "ellipsoid_axes",
        ],
        "stations" => &[
            "sx_mm",
            "sy_mm",
            "sz_mm",
            "s_orientation_arcsec",
            "s_scale_ppm",
        ],
        "sets" => &["s_offset_arcsec"],
        "scale_bars" => &["sigma_mm"],
        _ => &[],
    };
    columns.contains(&column)
}

/// The columns of result table `table` that are reliability (w-tests,
/// redundancy numbers, MDBs and their effect): left out with reliability =
/// false.
fn of_reliability(table: &str, column: &str) -> bool {
    match table {
        "observations" | "height_differences" | "angles" | "coordinate_differences" => {
            ["w", "r"].contains(&column)
                || ["w_", "r_", "mdb_", "ext_"]
                    .iter()
                    .any(|p| column.starts_with(p))
        }
        "stations" => column == "rms_w",
        "scale_bars" => ["w", "passed"].contains(&column),
        _ => false,
    }
}

/// The result table `name` (one of [`names`]) of `adj`, an adjustment of
/// `net` with `settings`: without the columns of what was not computed
/// (covariance = none, reliability = false).
pub fn table(net: &Network, settings: &Settings, adj: &Adjustment, name: &str) -> Option<Table> {
    let mut t = all_columns(net, settings, adj, name)?;
    t.columns.retain(|c| {
        (adj.covariance || !of_covariance(name, &c.name))
            && (adj.reliability || !of_reliability(name, &c.name))
    });
    Some(t)
}

fn all_columns(net: &Network, settings: &Settings, adj: &Adjustment, name: &str) -> Option<Table> {
    Some(match name {
        "summary" => summary(net, settings, adj, unchecked(net, adj).rows()),
        "points" => points(net, adj, settings.dimension),
        "stations" => stations(net, adj, settings.dimension),
        "sets" => sets(net, adj),
        "observations" => observations(net, settings, adj),
        "scale_bars" => scale_bars(net, settings, adj),
        "height_differences" => height_differences(net, adj),
        "coordinate_differences" => coordinate_differences(net, adj),
        "angles" => angles(net, adj),
        "rejected" => rejected(net, adj),
        "downweighted" => downweighted(net, adj),
        "variance_components" => variance_components(net, adj.variance.as_ref()?),
        "unchecked" => unchecked(net, adj),
        "solver" => {
            let mut solver = Record::new("solver");
            solver
                .list("cost_history", "", adj.report.cost_history.clone())
                .text("report", &adj.report.brief());
            solver.table()
        }
        _ => return None,
    })
}

/// Every result table of `adj`, an adjustment of `net` with `settings`.
pub fn tables(net: &Network, settings: &Settings, adj: &Adjustment) -> Vec<Table> {
    names(net, settings, adj)
        .into_iter()
        .filter_map(|n| table(net, settings, adj, n))
        .collect()
}

fn summary(net: &Network, settings: &Settings, adj: &Adjustment, unchecked: usize) -> Table {
    let mut s = Record::new("summary");
    let t = &adj.global_test;
    if !adj.pre_analysis {
        s.number("sigma0", "", adj.sigma0);
    }
    s.integer("dof", adj.dof as i64);
    if !adj.pre_analysis {
        s.integer("iterations", adj.report.iterations as i64)
            .bool("converged", adj.report.is_usable())
            .text("termination", adj.report.termination.as_str())
            .number("chi2", "", t.chi2)
            .number("chi2_lower", "", t.lower)
            .number("chi2_upper", "", t.upper)
            .bool("global_test_passed", t.passed);
    }
    s.integer("unknowns", adj.unknowns as i64)
        .integer("observations", adj.rows.len() as i64)
        .integer("normal_nonzeros", adj.normal_nonzeros as i64)
        .text("datum", settings.datum_kind().as_str())
        .text("weighting", settings.weighting.as_str())
        .text("dimension", settings.dimension.as_str())
        .text("earth_model", settings.earth_kind().as_str())
        .number("confidence", "", settings.confidence);
    if adj.pre_analysis {
        s.bool("pre_analysis", true).text("covariance", "a_priori");
    } else if settings.covariance != CovarianceKind::APosteriori {
        s.text("covariance", settings.covariance.as_str());
    }
    if adj.reliability {
        s.number("critical_w", "", settings.critical_w());
    } else {
        s.bool("reliability", false);
    }
    if let Some(r) = settings.robust {
        s.text("robust", r.kind.as_str())
            .number("robust_k", "", r.k)
            .integer("robust_rounds", adj.robust_rounds.unwrap_or(0) as i64)
            .bool("robust_converged", adj.robust_converged);
    }
    if let Some(v) = &adj.variance {
        s.text("variance_components", settings.variance_components.as_str())
            .integer("variance_component_rounds", v.rounds as i64)
            .bool("variance_components_converged", v.converged);
    }
    s.integer("face_two_reduced", net.face_two as i64);
    if adj.reliability {
        s.integer("unchecked_observations", unchecked as i64);
    }
    s.integer("warnings", net.warnings.len() as i64);
    s.table()
}

/// The standard deviation of entry `k` of a covariance block (3x3 or a
/// station's), 0 where rounding left its variance below 0.
fn sd<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(c: &Matrix<f64, R, C, S>, k: usize) -> f64 {
    c[(k, k)].max(0.0).sqrt()
}

/// `v`, or NaN (none) for every row where `leave_out`: the coordinates a
/// plan or height network does not adjust.
fn kept(v: Vec<f64>, leave_out: bool) -> Vec<f64> {
    if leave_out {
        vec![f64::NAN; v.len()]
    } else {
        v
    }
}

fn points(net: &Network, adj: &Adjustment, dimension: Dimension) -> Table {
    let left_out = |k: usize| !dimension.adjusts(k);
    let n = net.points.len();
    let mut t = Table::new("points", Shape::Rows);
    t.text("id", net.point_names.iter().cloned().map(Some).collect())
        .text(
            "role",
            net.points
                .iter()
                .map(|p| Some(p.role.as_str().to_string()))
                .collect(),
        );
    for (k, name) in ["x_mm", "y_mm", "z_mm"].iter().enumerate() {
        let v = adj.points.iter().map(|p| p[k]).collect();
        t.number(name, "mm", kept(v, left_out(k)));
    }
    for (k, name) in ["sx_mm", "sy_mm", "sz_mm"].iter().enumerate() {
        let v = adj.point_covariance.iter().map(|c| sd(c, k)).collect();
        t.number(name, "mm", kept(v, left_out(k)));
    }
    // The covariances between the axes, so that a point's full covariance
    // travels with it (a transformation document reads them).
    for (name, (i, j)) in [
        ("sxy_mm2", (0, 1)),
        ("sxz_mm2", (0, 2)),
        ("syz_mm2", (1, 2)),
    ] {
        let v = adj.point_covariance.iter().map(|c| c[(i, j)]).collect();
        t.number(name, "mm2", kept(v, left_out(i) || left_out(j)));
    }
    let e = &adj.point_ellipsoids;
    t.vectors(
        "ellipsoid_mm",
        "mm",
        3,
        e.iter().flat_map(|e| e.semi_axes_mm).collect(),
    );
    // Row k of the nine: the direction of semi-axis k (column k of `axes`).
    t.vectors(
        "ellipsoid_axes",
        "",
        9,
        e.iter()
            .flat_map(|e| (0..9).map(move |i| e.axes[(i % 3, i / 3)]))
            .collect(),
    );
    if let Some(h) = &adj.heights {
        t.number("h_mm", "mm", h.clone());
    }
    if let Some(mc) = &adj.monte_carlo_covariance {
        // A priori: the noise is drawn from the weights.
        for (k, name) in ["mc_sx_mm", "mc_sy_mm", "mc_sz_mm"].iter().enumerate() {
            t.number(name, "mm", mc.iter().map(|c| sd(c, k)).collect());
        }
    }
    debug_assert_eq!(t.rows(), n);
    t
}

/// One row per station: position, rotation (the matrix and its angles,
/// `conventions::fixed_xyz`), the hz orientation of a levelled station,
/// scale, their standard deviations, the number of readings and (with
/// residuals) the RMS of their normalised residuals.
fn stations(net: &Network, adj: &Adjustment, dimension: Dimension) -> Table {
    let s = &adj.stations;
    let mut t = Table::new("stations", Shape::Rows);
    t.text("id", net.station_names.iter().cloned().map(Some).collect());
    for (k, name) in ["x_mm", "y_mm", "z_mm"].iter().enumerate() {
        let v = s.iter().map(|s| s.t[k]).collect();
        t.number(name, "mm", kept(v, !dimension.adjusts(k)));
    }
    for (k, name) in ["sx_mm", "sy_mm", "sz_mm"].iter().enumerate() {
        let v = (0..s.len())
            .map(|i| sd(&adj.station_position_covariance(i), k))
            .collect();
        t.number(name, "mm", kept(v, !dimension.adjusts(k)));
    }
    t.vectors(
        "rotation",
        "",
        9,
        s.iter()
            .flat_map(|s| (0..9).map(move |i| s.rotation[(i / 3, i % 3)]))
            .collect(),
    );
    let angles: Vec<Vector3<f64>> = s.iter().map(|s| fixed_xyz(&s.rotation)).collect();
    for (k, name) in ["rx_deg", "ry_deg", "rz_deg"].iter().enumerate() {
        t.number(name, "deg", angles.iter().map(|a| a[k] / DEG).collect());
    }
    let levelled = |i: usize| net.stations[i].levelled;
    t.number(
        "hz_orientation_deg",
        "deg",
        (s.iter().zip(&net.stations))
            .map(|(s, st)| match s.kappa {
                Some(k) if st.oriented => (k / DEG).rem_euclid(360.0),
                _ => f64::NAN,
            })
            .collect(),
    );
    t.lists(
        "s_orientation_arcsec",
        "arcsec",
        (0..s.len())
            .map(|i| match net.stations[i].oriented {
                true => orientation_sd(&adj.station_covariance[i], levelled(i), &angles[i]),
                false => vec![f64::NAN],
            })
            .collect(),
    );
    t.number("scale", "", s.iter().map(|s| s.scale).collect())
        .number(
            "s_scale_ppm",
            "ppm",
            (0..s.len())
                .map(|i| {
                    let c = &adj.station_covariance[i];
                    if net.stations[i].free_scale {
                        sd(c, c.nrows() - net.stations[i].offsets() - 1) * 1e6
                    } else {
                        f64::NAN
                    }
                })
                .collect(),
        );
    let (readings, rms_w) = station_readings(net, adj);
    t.integer("readings", readings);
    if !adj.pre_analysis {
        t.number("rms_w", "", rms_w);
    }
    t
}

/// One row per direction set after a station's first: the offset of its
/// circle from the first set's, degrees in the instrument's sense of hz
/// (clockwise where it counts so), its standard deviation and the number
/// of its hz readings.
fn sets(net: &Network, adj: &Adjustment) -> Table {
    let (mut station, mut set, mut offset, mut sigma, mut readings) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    // Each station's directions per set.
    let mut count: Vec<Vec<i64>> = (net.stations.iter())
        .map(|s| vec![0; s.sets.len()])
        .collect();
    for o in &net.observations {
        if o.reading.value(Component::Hz).is_some() {
            count[o.station][o.set] += 1;
        }
    }
    for (i, st) in net.stations.iter().enumerate() {
        let sense = if st.clockwise { -1.0 } else { 1.0 };
        let c = &adj.station_covariance[i];
        let first = c.nrows() - st.offsets();
        for (k, (id, n)) in st.sets.iter().zip(&count[i]).enumerate().skip(1) {
            station.push(Some(net.station_names[i].clone()));
            set.push(Some(id.clone()));
            offset.push((sense * adj.stations[i].sets[k - 1] / DEG).rem_euclid(360.0));
            sigma.push(sd(c, first + k - 1) / ARCSEC);
            readings.push(*n);
        }
    }
    let mut t = Table::new("sets", Shape::Rows);
    t.text("station", station)
        .text("set", set)
        .number("offset_deg", "deg", offset)
        .number("s_offset_arcsec", "arcsec", sigma)
        .integer("readings", readings);
    t
}

/// The standard deviations of a station's orientation, arc seconds: of
/// `kappa` (levelled), or of the angles rx, ry, rz (not levelled; NaN at
/// gimbal lock), from the covariance of its parameters.
fn orientation_sd(c: &DMatrix<f64>, levelled: bool, angles: &Vector3<f64>) -> Vec<f64> {
    if levelled {
        return vec![sd(c, 3) / ARCSEC];
    }
    let w = c.fixed_view::<3, 3>(3, 3).into_owned();
    match fixed_xyz_rates(angles) {
        Some(a) => {
            let q = a * w * a.transpose();
            (0..3).map(|k| sd(&q, k) / ARCSEC).collect()
        }
        None => vec![f64::NAN; 3],
    }
}

/// Per station: the number of its observations, and the RMS of the
/// normalised residuals of their components (NaN where none has one).
fn station_readings(net: &Network, adj: &Adjustment) -> (Vec<i64>, Vec<f64>) {
    let n = net.stations.len();
    let mut readings = vec![0i64; n];
    for o in &net.observations {
        readings[o.station] += 1;
    }
    let (mut sum, mut count) = (vec![0.0; n], vec![0usize; n]);
    for r in &adj.rows {
        if let (RowKind::Reading { obs, .. }, Some(w)) = (r.kind, r.w) {
            let s = net.observations[obs].station;
            sum[s] += w * w;
            count[s] += 1;
        }
    }
    let rms = sum
        .iter()
        .zip(&count)
        .map(|(s, &c)| {
            if c == 0 {
                f64::NAN
            } else {
                (s / c as f64).sqrt()
            }
        })
        .collect();
    (readings, rms)
}

/// One row per observation (input order): `w` the largest normalised
/// residual in magnitude and `ext_mm` the largest external reliability of
/// its components, then per component the value measured (in degrees or
/// mm, as the core used it: face II reduced, zenith angles corrected for
/// refraction), the standard deviation it was weighted with, the residual,
/// w, redundancy, MDB, its effect on the point and (robust estimation) the
/// weight factor. A pre-analysis has no residuals.
fn observations(net: &Network, settings: &Settings, adj: &Adjustment) -> Table {
    let m = net.observations.len();
    let comps = components(adj);
    let slot = |c: Component| comps.iter().position(|x| *x == c).expect("listed");
    let [mut measured, mut sigma, mut res, mut w, mut r, mut mdb, mut effect, mut f]: [Vec<f64>;
        8] = std::array::from_fn(|_| vec![f64::NAN; m * comps.len()]);
    let mut w_max = vec![f64::NAN; m];
    let mut ext = vec![f64::NAN; m];
    for row in &adj.rows {
        let RowKind::Reading { obs, component } = row.kind else {
            continue;
        };
        let (_, factor) = component.unit();
        let at = obs * comps.len() + slot(component);
        measured[at] = row.measured * component.value_unit().1;
        sigma[at] = row.sigma * factor;
        res[at] = row.residual * factor;
        r[at] = row.redundancy;
        f[at] = row.weight_factor;
        if let Some(v) = row.w {
            w[at] = v;
            if w_max[obs].is_nan() || v.abs() > w_max[obs].abs() {
                w_max[obs] = v;
            }
        }
        if let Some(b) = row.mdb {
            mdb[at] = b * factor;
        }
        if let Some(e) = row.mdb_effect_mm {
            effect[at] = e;
            if ext[obs].is_nan() || e > ext[obs] {
                ext[obs] = e;
            }
        }
    }
    let (stations, points): (Vec<_>, Vec<_>) = (0..m)
        .map(|i| {
            let (s, p) = net.names_of(i);
            (Some(s.to_string()), Some(p.to_string()))
        })
        .unzip();
    let mut t = Table::new("observations", Shape::Rows);
    t.text("station", stations).text("point", points);
    if net.stations.iter().any(|s| s.offsets() > 0) {
        t.text(
            "set",
            (net.observations.iter()).map(|o| set_of(net, o)).collect(),
        );
    }
    let adjusted = !adj.pre_analysis;
    if adjusted {
        t.number("w", "", w_max);
    }
    t.number("ext_mm", "mm", ext);
    let column = |v: &[f64], k: usize| (0..m).map(|i| v[i * comps.len() + k]).collect::<Vec<f64>>();
    for (k, c) in comps.iter().enumerate() {
        let (unit, _) = c.unit();
        let (value_unit, _) = c.value_unit();
        let name = c.as_str();
        t.number(
            &format!("measured_{name}_{value_unit}"),
            value_unit,
            column(&measured, k),
        );
        t.number(c.sigma_column(), unit, column(&sigma, k));
        if adjusted {
            t.number(&format!("res_{name}_{unit}"), unit, column(&res, k))
                .number(&format!("w_{name}"), "", column(&w, k));
        }
        t.number(&format!("r_{name}"), "", column(&r, k))
            .number(&format!("mdb_{name}_{unit}"), unit, column(&mdb, k))
            .number(&format!("ext_{name}_mm"), "mm", column(&effect, k));
        if settings.robust.is_some() {
            t.number(&format!("f_{name}"), "", column(&f, k));
        }
    }
    if adjusted {
        let v = residual_vectors(net, adj);
        for (axis, name) in ["vector_x_mm", "vector_y_mm", "vector_z_mm"]
            .iter()
            .enumerate()
        {
            t.number(name, "mm", v.iter().map(|v| v[axis]).collect());
        }
    }
    t
}

/// Each reading's residual vector: the move of its point, in the network's
/// axes, that the reading's residuals amount to, to first order. In the
/// instrument's frame it is the `d` with `G d = r` (least-norm where the
/// reading has fewer than three components), `G` the gradients of its
/// components at the adjusted point, `r` their residuals (measured minus
/// adjusted); then `s R d`. NaN for a reading without residuals.
fn residual_vectors(net: &Network, adj: &Adjustment) -> Vec<Vector3<f64>> {
    let mut read: Vec<Vec<(Component, f64)>> = vec![Vec::new(); net.observations.len()];
    for row in &adj.rows {
        if let RowKind::Reading { obs, component } = row.kind {
            read[obs].push((component, row.residual));
        }
    }
    (net.observations.iter().zip(read))
        .map(|(o, read)| {
            let st = &adj.stations[o.station];
            let x = st.rotation.transpose() * (adj.points[o.point] - st.t) / st.scale;
            let g = DMatrix::from_fn(read.len(), 3, |i, j| read[i].0.predict(&x).1[j]);
            let r = nalgebra::DVector::from_iterator(read.len(), read.iter().map(|c| c.1));
            let d = (&g * g.transpose())
                .try_inverse()
                .map(|gg| g.transpose() * gg * r);
            match d {
                Some(d) if !read.is_empty() => {
                    st.rotation * Vector3::new(d[0], d[1], d[2]) * st.scale
                }
                _ => Vector3::repeat(f64::NAN),
            }
        })
        .collect()
}

/// The id of the direction set a reading is of (None without hz, or in
/// the set of the readings given none).
pub(super) fn set_of(net: &Network, o: &Observation) -> Option<String> {
    (o.reading.value(Component::Hz).is_some())
        .then(|| net.stations[o.station].sets.get(o.set).cloned())
        .flatten()
        .filter(|s| !s.is_empty())
}

fn scale_bars(net: &Network, settings: &Settings, adj: &Adjustment) -> Table {
    let bars = &net.scale_bars;
    let name = |p: usize| Some(net.point_names[p].clone());
    let mut t = Table::new("scale_bars", Shape::Rows);
    t.text("id", net.bar_names.iter().cloned().map(Some).collect())
        .text("point_a", bars.iter().map(|b| name(b.point_a)).collect())
        .text("point_b", bars.iter().map(|b| name(b.point_b)).collect())
        .text(
            "use",
            bars.iter()
                .map(|b| Some(b.use_.as_str().to_string()))
                .collect(),
        )
        .number(
            "length_mm",
            "mm",
            bars.iter().map(|b| b.length_mm).collect(),
        );
    if !adj.pre_analysis {
        t.number(
            "adjusted_mm",
            "mm",
            adj.bars.iter().map(|b| b.adjusted_mm).collect(),
        )
        .number(
            "error_mm",
            "mm",
            adj.bars.iter().map(|b| b.error_mm).collect(),
        );
    }
    t.number(
        "sigma_mm",
        "mm",
        adj.bars.iter().map(|b| b.sigma_mm).collect(),
    );
    if !adj.pre_analysis {
        let w = bar_w(net, adj);
        let critical = settings.critical_w();
        t.number("w", "", w.clone()).bool(
            "passed",
            w.iter()
                .map(|w| (!w.is_nan()).then_some(w.abs() <= critical))
                .collect(),
        );
    }
    t
}

/// One row per height difference (input order): measured, adjusted, its
/// sigma, residual, w, redundancy and MDB (a pre-analysis: no residuals).
fn height_differences(net: &Network, adj: &Adjustment) -> Table {
    let dh = &net.height_differences;
    let m = dh.len();
    let [mut adjusted, mut res, mut w, mut r, mut mdb]: [Vec<f64>; 5] =
        std::array::from_fn(|_| vec![f64::NAN; m]);
    for row in &adj.rows {
        if let RowKind::HeightDifference { index } = row.kind {
            adjusted[index] = row.measured - row.residual;
            res[index] = row.residual;
            w[index] = row.w.unwrap_or(f64::NAN);
            r[index] = row.redundancy;
            mdb[index] = row.mdb.unwrap_or(f64::NAN);
        }
    }
    let name = |p: usize| Some(net.point_names[p].clone());
    let mut t = Table::new("height_differences", Shape::Rows);
    t.text("from", dh.iter().map(|d| name(d.from)).collect())
        .text("to", dh.iter().map(|d| name(d.to)).collect())
        .number("dh_mm", "mm", dh.iter().map(|d| d.dh_mm).collect())
        .number("sigma_mm", "mm", dh.iter().map(|d| d.sigma_mm).collect());
    if !adj.pre_analysis {
        t.number("adjusted_mm", "mm", adjusted)
            .number("res_mm", "mm", res)
            .number("w", "", w);
    }
    t.number("r", "", r).number("mdb_mm", "mm", mdb);
    t
}

/// One row per angle (input order): measured and adjusted (degrees, in the
/// instrument's sense of hz), its sigma, residual, w, redundancy and MDB
/// (arc seconds; a pre-analysis: no residuals).
fn angles(net: &Network, adj: &Adjustment) -> Table {
    let angles = &net.angles;
    let m = angles.len();
    let [mut adjusted, mut res, mut w, mut r, mut mdb]: [Vec<f64>; 5] =
        std::array::from_fn(|_| vec![f64::NAN; m]);
    let sense = |a: &Angle| {
        if net.stations[a.station].clockwise {
            -1.0
        } else {
            1.0
        }
    };
    for row in &adj.rows {
        if let RowKind::Angle { index } = row.kind {
            let s = sense(&angles[index]);
            adjusted[index] = (s * (row.measured - row.residual) / DEG).rem_euclid(360.0);
            res[index] = s * row.residual / ARCSEC;
            w[index] = s * row.w.unwrap_or(f64::NAN);
            r[index] = row.redundancy;
            mdb[index] = row.mdb.unwrap_or(f64::NAN) / ARCSEC;
        }
    }
    let name = |p: usize| Some(net.point_names[p].clone());
    let mut t = Table::new("angles", Shape::Rows);
    t.text(
        "station",
        angles
            .iter()
            .map(|a| Some(net.station_names[a.station].clone()))
            .collect(),
    )
    .text("from", angles.iter().map(|a| name(a.from)).collect())
    .text("to", angles.iter().map(|a| name(a.to)).collect())
    .number(
        "angle_deg",
        "deg",
        angles
            .iter()
            .map(|a| (sense(a) * a.angle_rad / DEG).rem_euclid(360.0))
            .collect(),
    )
    .number(
        "sigma_arcsec",
        "arcsec",
        angles.iter().map(|a| a.sigma_rad / ARCSEC).collect(),
    );
    if !adj.pre_analysis {
        t.number("adjusted_deg", "deg", adjusted)
            .number("res_arcsec", "arcsec", res)
            .number("w", "", w);
    }
    t.number("r", "", r).number("mdb_arcsec", "arcsec", mdb);
    t
}

/// One row per coordinate difference (input order): measured, its
/// residual vector (measured minus adjusted, mm), and of its three whitened
/// rows the largest |w| and the smallest redundancy number.
fn coordinate_differences(net: &Network, adj: &Adjustment) -> Table {
    let cd = &net.coordinate_differences;
    let m = cd.len();
    let mut adjusted = vec![f64::NAN; 3 * m];
    let [mut w, mut r]: [Vec<f64>; 2] = std::array::from_fn(|_| vec![f64::NAN; m]);
    for row in &adj.rows {
        if let RowKind::CoordinateDifference { index, .. } = row.kind {
            if let Some(v) = row.w {
                if w[index].is_nan() || v.abs() > w[index].abs() {
                    w[index] = v;
                }
            }
            r[index] = if r[index].is_nan() {
                row.redundancy
            } else {
                r[index].min(row.redundancy)
            };
        }
    }
    for (i, d) in cd.iter().enumerate() {
        let a = adj.points[d.to] - adj.points[d.from];
        adjusted[3 * i..3 * i + 3].copy_from_slice(a.as_slice());
    }
    let name = |p: usize| Some(net.point_names[p].clone());
    let mut t = Table::new("coordinate_differences", Shape::Rows);
    t.text("from", cd.iter().map(|d| name(d.from)).collect())
        .text("to", cd.iter().map(|d| name(d.to)).collect());
    for (k, axis) in ["dx", "dy", "dz"].iter().enumerate() {
        t.number(
            &format!("{axis}_mm"),
            "mm",
            cd.iter().map(|d| d.d_mm[k]).collect(),
        );
    }
    if !adj.pre_analysis {
        for (k, axis) in ["dx", "dy", "dz"].iter().enumerate() {
            t.number(
                &format!("res_{axis}_mm"),
                "mm",
                cd.iter()
                    .enumerate()
                    .map(|(i, d)| d.d_mm[k] - adjusted[3 * i + k])
                    .collect(),
            );
        }
        t.number("w", "", w);
    }
    t.number("r", "", r);
    t
}

/// Each scale bar's error in its standard deviations: a check bar's error
/// over sqrt(sigma_calibrated^2 + sigma_adjusted^2), a constraint bar's
/// normalised residual (its w, signed as the error); NaN where nothing
/// checks it.
fn bar_w(net: &Network, adj: &Adjustment) -> Vec<f64> {
    let mut w: Vec<f64> = net
        .scale_bars
        .iter()
        .zip(&adj.bars)
        .map(|(bar, r)| match bar.use_ {
            BarUse::Check => {
                let sd = bar.sigma_mm.hypot(r.sigma_mm);
                if sd > 0.0 {
                    r.error_mm / sd
                } else {
                    f64::NAN
                }
            }
            BarUse::Constraint => f64::NAN,
        })
        .collect();
    for row in &adj.rows {
        if let (RowKind::Bar { bar }, Some(v)) = (row.kind, row.w) {
            // The residual is calibrated minus adjusted: signed as the error.
            w[bar] = -v;
        }
    }
    w
}

/// The observations data snooping rejected, in the order rejected.
fn rejected(net: &Network, adj: &Adjustment) -> Table {
    let n = adj.rejected.len();
    let mut cols: [Vec<Option<String>>; 4] = std::array::from_fn(|_| Vec::with_capacity(n));
    let (mut arcsec, mut mm) = (vec![f64::NAN; n], vec![f64::NAN; n]);
    for (i, r) in adj.rejected.iter().enumerate() {
        let (component, station, point, bar, residual) = match r.subject.kind {
            RowKind::Reading { obs, component } => {
                let (s, p) = net.names_of(obs);
                let (unit, factor) = component.unit();
                let v = r.subject.residual * factor;
                if unit == "arcsec" {
                    arcsec[i] = v;
                } else {
                    mm[i] = v;
                }
                (
                    component.as_str(),
                    Some(s.to_string()),
                    Some(p.to_string()),
                    None,
                    None,
                )
            }
            RowKind::Bar { bar } => (
                "length",
                None,
                None,
                Some(net.bar_names[bar].clone()),
                Some(r.subject.residual),
            ),
            RowKind::Control { point, axis } => (
                ["x", "y", "z"][axis],
                None,
                Some(net.point_names[point].clone()),
                None,
                Some(r.subject.residual),
            ),
            RowKind::CoordinateDifference { index, axis } => {
                let d = &net.coordinate_differences[index];
                (
                    ["dx", "dy", "dz"][axis],
                    None,
                    Some(format!(
                        "{} to {}",
                        net.point_names[d.from], net.point_names[d.to]
                    )),
                    None,
                    None,
                )
            }
            RowKind::HeightDifference { index } => {
                let d = &net.height_differences[index];
                (
                    "dh",
                    None,
                    Some(format!(
                        "{} to {}",
                        net.point_names[d.from], net.point_names[d.to]
                    )),
                    None,
                    Some(r.subject.residual),
                )
            }
            RowKind::Orientation { station } => (
                "orientation",
                Some(net.station_names[station].clone()),
                None,
                None,
                Some(r.subject.residual),
            ),
            RowKind::ControlGroup { group, row } => (
                ["x", "y", "z"][row % 3],
                None,
                Some(net.point_names[net.control_groups[group].points[row / 3]].clone()),
                None,
                Some(r.subject.residual),
            ),
            RowKind::Angle { index } => {
                let a = &net.angles[index];
                arcsec[i] = r.subject.residual / ARCSEC;
                (
                    "angle",
                    Some(net.station_names[a.station].clone()),
                    Some(format!(
                        "{} to {}",
                        net.point_names[a.from], net.point_names[a.to]
                    )),
                    None,
                    None,
                )
            }
            RowKind::Centring { station, axis } => (
                ["centring_x", "centring_y", "centring_z"][axis],
                Some(net.station_names[station].clone()),
                Some(net.point_names[net.stations[station].over.expect("set up").point].clone()),
                None,
                Some(r.subject.residual),
            ),
        };
        if let Some(v) = residual {
            mm[i] = v;
        }
        cols[0].push(Some(component.to_string()));
        cols[1].push(station);
        cols[2].push(point);
        cols[3].push(bar);
    }
    let [component, station, point, bar] = cols;
    let mut t = Table::new("rejected", Shape::Rows);
    t.integer(
        "round",
        adj.rejected.iter().map(|r| r.round as i64).collect(),
    )
    .number("w", "", adj.rejected.iter().map(|r| r.statistic).collect())
    .text("component", component)
    .text("station", station)
    .text("point", point)
    .text("scale_bar", bar)
    .number("residual_arcsec", "arcsec", arcsec)
    .number("residual_mm", "mm", mm)
    .text(
        "reason",
        adj.rejected
            .iter()
            .map(|r| {
                Some(format!(
                    "|w| = {:.2} > {:.2}",
                    r.statistic.abs(),
                    r.critical
                ))
            })
            .collect(),
    );
    t
}

/// One row per group of the variance component estimation: instrument,
/// component kind, the factor on its stated sigmas with its standard
/// deviation and test, its redundancy share and rows.
fn variance_components(net: &Network, v: &VarianceEstimation) -> Table {
    let c = &v.components;
    let mut t = Table::new("variance_components", Shape::Rows);
    t.text(
        "instrument",
        c.iter()
            .map(|c| Some(net.instrument_names[c.instrument].clone()))
            .collect(),
    )
    .text(
        "component",
        c.iter().map(|c| Some(c.component.to_string())).collect(),
    )
    .number("factor", "", c.iter().map(|c| c.factor).collect())
    .number("sd_factor", "", c.iter().map(|c| c.sd).collect())
    .bool("passed", c.iter().map(|c| c.passed).collect())
    .number("redundancy", "", c.iter().map(|c| c.redundancy).collect())
    .integer("rows", c.iter().map(|c| c.rows as i64).collect());
    t
}

/// Robust estimation: the reading components whose weight it took below half.
fn downweighted(net: &Network, adj: &Adjustment) -> Table {
    let (mut station, mut point, mut component, mut factor, mut w) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for r in &adj.rows {
        if let RowKind::Reading { obs, component: c } = r.kind {
            if r.weight_factor < 0.5 {
                let (s, p) = net.names_of(obs);
                station.push(Some(s.to_string()));
                point.push(Some(p.to_string()));
                component.push(Some(c.as_str().to_string()));
                factor.push(r.weight_factor);
                w.push(r.w.unwrap_or(f64::NAN));
            }
        }
    }
    let mut t = Table::new("downweighted", Shape::Rows);
    t.text("station", station)
        .text("point", point)
        .text("component", component)
        .number("factor", "", factor)
        .number("w", "", w);
    t
}

/// The reading components nothing checks (no MDB): "station -> point component".
fn unchecked(net: &Network, adj: &Adjustment) -> Table {
    let list = adj
        .rows
        .iter()
        .filter(|r| r.mdb.is_none())
        .filter_map(|r| match r.kind {
            RowKind::Reading { obs, component } => {
                let (s, p) = net.names_of(obs);
                Some(Some(format!("{s} -> {p} {}", component.as_str())))
            }
            _ => None,
        })
        .collect();
    let mut t = Table::new("unchecked", Shape::List);
    t.text("observation", list);
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::adjust;
    use crate::network::simulate::RocketSled;

    /// Moved by its residual vector, a reading's point is predicted with
    /// the reading's measured values to first order: within 1e-3 of the
    /// residual and the second-order term |d|^2 / rho (over rho again for
    /// an angle; rho the distance); a wrong sign or turn misses by the
    /// whole residual. A Cartesian reading's vector is its residuals turned
    /// by the station, exactly.
    #[test]
    fn residual_vectors_move_the_point_onto_the_reading() {
        let sim = RocketSled {
            markers: 40,
            ..Default::default()
        }
        .simulate();
        let mut net = sim.network;
        // The free stations' readings as points in their frames.
        for o in net.observations.iter_mut() {
            if !net.stations[o.station].levelled {
                let xyz_mm = crate::network::initial::local_point(&o.reading).unwrap();
                o.reading = Reading::Cartesian {
                    xyz_mm,
                    s_xyz_mm: None,
                };
            }
        }
        let adj = adjust(&net, &Settings::default()).unwrap();
        let vectors = residual_vectors(&net, &adj);
        let (mut polar, mut cartesian) = (0, 0);
        for row in &adj.rows {
            let RowKind::Reading { obs, component } = row.kind else {
                continue;
            };
            let o = &net.observations[obs];
            let st = &adj.stations[o.station];
            let local = |x: Vector3<f64>| st.rotation.transpose() * (x - st.t) / st.scale;
            let x = adj.points[o.point];
            let moved = component.predict(&local(x + vectors[obs])).0;
            let change = component.residual(moved, component.predict(&local(x)).0);
            let rho = local(x).norm() * st.scale;
            let angle = matches!(component, Component::Hz | Component::V | Component::Az);
            let second = vectors[obs].norm_squared() / rho / if angle { rho } else { 1.0 };
            assert!(
                (change - row.residual).abs() <= 1e-3 * row.residual.abs() + second,
                "{component:?}: {change} for {}",
                row.residual
            );
            if matches!(component, Component::X) {
                let r: Vec<f64> = (adj.rows.iter())
                    .filter(|r| matches!(r.kind, RowKind::Reading { obs: o, .. } if o == obs))
                    .map(|r| r.residual)
                    .collect();
                let turned = st.rotation * Vector3::new(r[0], r[1], r[2]) * st.scale;
                assert!((turned - vectors[obs]).norm() < 1e-12 * (1.0 + turned.norm()));
                cartesian += 1;
            } else {
                polar += 1;
            }
        }
        assert!(polar > 100 && cartesian > 30, "{polar} {cartesian}");
    }
}
