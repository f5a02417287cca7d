//! The free datum's covariance is the minimum-trace one: the point blocks
//! of the bordered inverse [[N, E], [E^T, 0]]^-1 with E = W G, G the null
//! space of the full normal matrix N (from its eigen-decomposition, not
//! from the datum's motion basis) and W the selection of the markers'
//! coordinates, computed densely here at the adjusted solution. It does not
//! depend on the order of the tables.

use metronet_core::network::model::{vertical, Pose};
use metronet_core::network::simulate::RocketSled;
use metronet_core::network::*;
use metronet_core::transform::{fit, Method, Model, Options};
use nalgebra::{DMatrix, Matrix3};

/// A short flat track (the simulation's sphere made so large that the flat
/// model holds): total stations levelled or not, trackers free. Without a
/// levelled station the markers on their line cannot hold the rotation
/// about it, so the temporary markers join the datum points.
fn network(levelled: bool) -> Network {
    sled(30, 5, levelled)
}

fn sled(markers: usize, seed: u64, levelled: bool) -> Network {
    let mut net = RocketSled {
        markers,
        earth_radius_m: 1.0e12,
        refraction_k: 0.0,
        seed,
        ..Default::default()
    }
    .simulate()
    .network;
    for s in &mut net.stations {
        s.levelled &= levelled;
    }
    if !levelled {
        for p in &mut net.points {
            if p.role == Role::Temporary {
                p.role = Role::Marker;
            }
        }
    }
    net
}

fn free_flat() -> Settings {
    Settings {
        datum: Datum::Free,
        earth: EarthModel::Flat,
        ..Default::default()
    }
}

/// The full normal matrix N of an adjustment at its solution (unknowns:
/// every point's coordinates, then every station's parameters) and its
/// null space G (columns), from the eigen-decomposition of N scaled to a
/// unit diagonal (angles and lengths differ by 1e10).
fn dense_normal(net: &Network, adj: &Adjustment) -> (DMatrix<f64>, DMatrix<f64>) {
    let earth = EarthModel::Flat;
    let poses: Vec<Pose> = net
        .stations
        .iter()
        .zip(&adj.stations)
        .map(|(st, r)| {
            let local = vertical(&r.t, &earth).0.transpose() * r.rotation;
            Pose {
                t: r.t,
                r: r.rotation,
                kappa: local[(1, 0)].atan2(local[(0, 0)]),
                s: r.scale,
                levelled: st.levelled,
                free_scale: st.free_scale,
                sets: Vec::new(),
            }
        })
        .collect();
    let np = 3 * net.points.len();
    let mut first = Vec::new();
    let mut n = np;
    for p in &poses {
        first.push(n);
        n += p.param_count();
    }
    let mut normal = DMatrix::<f64>::zeros(n, n);
    for row in &adj.rows {
        let RowKind::Reading { obs, component } = row.kind else {
            panic!("only readings in this network");
        };
        let o = &net.observations[obs];
        let pose = &poses[o.station];
        let (x, js, jp) = pose.local(&earth, &adj.points[o.point]);
        let g = component.predict(&x).1;
        let mut j = Vec::new();
        for k in 0..3 {
            j.push((3 * o.point + k, (g * jp)[k]));
        }
        for k in 0..pose.param_count() {
            j.push((first[o.station] + k, (g * js)[k]));
        }
        let w = 1.0 / (row.sigma * row.sigma);
        for &(a, va) in &j {
            for &(b, vb) in &j {
                normal[(a, b)] += va * w * vb;
            }
        }
    }
    let d: Vec<f64> = (0..n).map(|i| normal[(i, i)].sqrt()).collect();
    let scaled = DMatrix::from_fn(n, n, |a, b| normal[(a, b)] / (d[a] * d[b]));
    let eig = scaled.symmetric_eigen();
    let null: Vec<usize> = (0..n)
        .filter(|i| eig.eigenvalues[*i].abs() < 1e-9)
        .collect();
    let expected = if net.stations.iter().any(|s| s.levelled) {
        4
    } else {
        6
    };
    assert_eq!(null.len(), expected, "datum defect");
    let g = DMatrix::from_fn(n, null.len(), |i, c| eig.eigenvectors[(i, null[c])] / d[i]);
    (normal, g)
}

/// W: the selection of the markers' coordinates among the unknowns.
fn markers(net: &Network, n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |i, j| {
        let marker = i < 3 * net.points.len() && net.points[i / 3].role == Role::Marker;
        if i == j && marker {
            1.0
        } else {
            0.0
        }
    })
}

fn point_blocks(q: &DMatrix<f64>, points: usize) -> Vec<Matrix3<f64>> {
    (0..points)
        .map(|p| Matrix3::from_fn(|r, c| q[(3 * p + r, 3 * p + c)]))
        .collect()
}

/// The track datum from the first to the last marker, flat.
fn track_flat() -> Settings {
    Settings {
        datum: Datum::Track {
            first: None,
            last: None,
        },
        ..free_flat()
    }
}

/// The minimum-trace cofactor of every point, by the dense bordered inverse
/// [[N, W G], [(W G)^T, 0]]^-1.
fn bordered_point_cofactors(net: &Network, adj: &Adjustment) -> Vec<Matrix3<f64>> {
    let (normal, g) = dense_normal(net, adj);
    let n = normal.nrows();
    let e = markers(net, n) * &g;
    let m = g.ncols();
    let mut bordered = DMatrix::<f64>::zeros(n + m, n + m);
    bordered.view_mut((0, 0), (n, n)).copy_from(&normal);
    bordered.view_mut((0, n), (n, m)).copy_from(&e);
    bordered.view_mut((n, 0), (m, n)).copy_from(&e.transpose());
    let inverse = bordered
        .lu()
        .try_inverse()
        .expect("regular bordered matrix");
    point_blocks(&inverse.view((0, 0), (n, n)).into_owned(), net.points.len())
}

fn compare(adj: &Adjustment, expected: &[Matrix3<f64>], what: &str) {
    let variance = adj.sigma0 * adj.sigma0;
    let mut worst: f64 = 0.0;
    for (c, q) in adj.point_covariance.iter().zip(expected) {
        let scale = q.diagonal().max();
        worst = worst.max((c / variance - q).abs().max() / scale);
    }
    assert!(
        worst < 1e-9,
        "{what}: largest relative difference {worst:e}"
    );
}

#[test]
fn free_datum_covariance_is_the_minimum_trace_one() {
    for levelled in [true, false] {
        let net = network(levelled);
        let adj = adjust(&net, &free_flat()).unwrap();
        let expected = bordered_point_cofactors(&net, &adj);
        compare(&adj, &expected, &format!("levelled {levelled}"));
        // The minimum trace over the markers: their covariance's trace is at
        // most that of any other datum.
        let track = adjust(&net, &track_flat());
        if let Ok(track) = track {
            let trace = |a: &Adjustment| -> f64 {
                (net.points.iter().zip(&a.point_covariance))
                    .filter(|(p, _)| p.role == Role::Marker)
                    .map(|(_, c)| c.trace())
                    .sum()
            };
            assert!(trace(&adj) < trace(&track));
        }
    }
}

#[test]
fn free_datum_covariance_does_not_depend_on_the_station_order() {
    for levelled in [true, false] {
        let net = network(levelled);
        let adj = adjust(&net, &free_flat()).unwrap();
        let mut reversed = net.clone();
        let s = net.stations.len();
        reversed.stations.reverse();
        reversed.station_names.reverse();
        for o in &mut reversed.observations {
            o.station = s - 1 - o.station;
        }
        let again = adjust(&reversed, &free_flat()).unwrap();
        let expected: Vec<Matrix3<f64>> = again
            .point_covariance
            .iter()
            .map(|c| c / (again.sigma0 * again.sigma0))
            .collect();
        compare(
            &adj,
            &expected,
            &format!("reversed stations, levelled {levelled}"),
        );
        let moved = adj
            .points
            .iter()
            .zip(&again.points)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(moved < 1e-6, "points moved by {moved} mm");
    }
}

#[test]
fn free_datum_is_the_s_transformation_of_the_track_datum() {
    // The track datum is minimal (the first marker, the last one's y): its
    // cofactor is N's inverse without those four unknowns (here densely),
    // equal to the adjustment's; S = I - G (G^T W G)^-1 G^T W carries it to
    // the inner constraints over the markers, and the rotation from the
    // track frame to the free datum's into its frame: the free datum's.
    for (count, seed) in [(30, 5), (25, 6), (25, 7)] {
        let net = sled(count, seed, true);
        let track = adjust(&net, &track_flat()).unwrap();
        let (normal, g) = dense_normal(&net, &track);
        let n = normal.nrows();
        let datum = net.datum_points();
        let (first, last) = (datum[0], datum[datum.len() - 1]);
        let held = [3 * first, 3 * first + 1, 3 * first + 2, 3 * last + 1];
        let keep: Vec<usize> = (0..n).filter(|i| !held.contains(i)).collect();
        let reduced = DMatrix::from_fn(keep.len(), keep.len(), |a, b| normal[(keep[a], keep[b])]);
        let inverse = reduced.try_inverse().expect("the track datum is minimal");
        let mut q_track = DMatrix::<f64>::zeros(n, n);
        for (a, &i) in keep.iter().enumerate() {
            for (b, &j) in keep.iter().enumerate() {
                q_track[(i, j)] = inverse[(a, b)];
            }
        }
        compare(
            &track,
            &point_blocks(&q_track, net.points.len()),
            "track datum",
        );
        let w = markers(&net, n);
        let a = (g.transpose() * &w * &g)
            .try_inverse()
            .expect("datum points span G");
        let s = DMatrix::<f64>::identity(n, n) - &g * a * g.transpose() * &w;
        let q_free = &s * q_track * s.transpose();
        let free = adjust(&net, &free_flat()).unwrap();
        let r = fit(
            &track.points,
            &free.points,
            None,
            None,
            Model::Rigid,
            Method::Ls,
            &Options::default(),
        )
        .unwrap()
        .transform
        .rotation()
        .unwrap();
        let carried: Vec<Matrix3<f64>> = point_blocks(&q_free, net.points.len())
            .iter()
            .map(|q| r * q * r.transpose())
            .collect();
        compare(&free, &carried, &format!("S-transformed, seed {seed}"));
    }
}
