//! Naming a datum defect by its motions. When the normal matrix N is
//! singular, the LDL^T pivots that vanish mark a set Z of unknowns whose
//! removal leaves N_BB regular; every z in Z then spans one null vector,
//! `v_z = e_z - N_BB^-1 N_Bz` (N v_z = 0), a motion of the network that no
//! observation sees. Each is described by what it moves: a single point
//! along a direction; a set of points (and the stations with them) by the
//! rigid or similarity motion it is (translation, rotation about an axis,
//! scale), fitted to the points' displacements; else as a deformation.

use super::datum::motion_basis;
use super::solver::Layout;
use super::sparse::SparseSpd;
use super::types::Network;
use crate::conventions::skew;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// A displacement smaller than this fraction of the largest is no motion.
const MOVES: f64 = 1e-6;
/// The relative residual below which a fitted motion is taken as exact.
const FITS: f64 = 1e-4;

/// The null vectors of `values` (the normal matrix in the pattern of
/// `normal`), one per unknown in `zero`, each refined twice against N
/// applied through the Jacobian (`times_n`: v -> J^T W J v), so that what
/// the observations see of a true null vector falls to rounding (eps^2 of
/// it). Refactorises `normal`.
pub(super) fn null_vectors(
    normal: &mut SparseSpd,
    values: &[f64],
    zero: &[usize],
    times_n: &dyn Fn(&[f64]) -> Vec<f64>,
) -> Vec<Vec<f64>> {
    let n = normal.size();
    // Where each unknown is in `zero`, if it is.
    let mut slot: Vec<Option<usize>> = vec![None; n];
    for (k, &i) in zero.iter().enumerate() {
        slot[i] = Some(k);
    }
    let in_zero = |i: usize| slot[i].is_some();
    let (col_ptr, row_idx) = normal.pattern();
    let mut decoupled = values.to_vec();
    let mut columns: Vec<Vec<f64>> = vec![vec![0.0; n]; zero.len()];
    for c in 0..n {
        for e in col_ptr[c] as usize..col_ptr[c + 1] as usize {
            let r = row_idx[e] as usize;
            // The columns of N at the zero pivots, for the right-hand sides.
            if let Some(k) = slot[c] {
                columns[k][r] = values[e];
            }
            if let Some(k) = slot[r] {
                columns[k][c] = values[e];
            }
            if in_zero(r) || in_zero(c) {
                decoupled[e] = if r == c { 1.0 } else { 0.0 };
            }
        }
    }
    if normal.factorize(&decoupled).is_err() {
        return Vec::new();
    }
    zero.iter()
        .zip(columns)
        .map(|(&z, col)| {
            let mut b: Vec<f64> = col
                .iter()
                .enumerate()
                .map(|(i, v)| if in_zero(i) { 0.0 } else { -v })
                .collect();
            normal.solve(&mut b);
            b[z] = 1.0;
            // Iterative refinement: (N v)_B, solved with N_BB, taken off v_B.
            for _ in 0..2 {
                let mut r = times_n(&b);
                for &i in zero {
                    r[i] = 0.0;
                }
                normal.solve(&mut r);
                for (v, d) in b.iter_mut().zip(r) {
                    *v -= d;
                }
            }
            b
        })
        .collect()
}

/// Every null vector in words.
pub(super) fn describe(
    net: &Network,
    layout: &Layout,
    points: &[Vector3<f64>],
    null: &[Vec<f64>],
) -> Vec<String> {
    // The network's size (at least 1 mm), to weigh rotations against translations.
    let size = centroid_spread(points.iter()).1.max(1.0);
    null.iter()
        .map(|v| describe_one(net, layout, points, size, v))
        .collect()
}

/// The centroid of the points and their RMS distance from it (mm).
fn centroid_spread<'a>(
    points: impl Iterator<Item = &'a Vector3<f64>> + Clone,
) -> (Vector3<f64>, f64) {
    let count = points.clone().count().max(1) as f64;
    let c = points.clone().sum::<Vector3<f64>>() / count;
    let rms = (points.map(|p| (p - c).norm_squared()).sum::<f64>() / count).sqrt();
    (c, rms)
}

fn displacement(layout: &Layout, v: &[f64], p: usize) -> Vector3<f64> {
    Vector3::from_fn(|a, _| {
        let i = layout.point[p][a];
        if i == usize::MAX {
            0.0
        } else {
            v[i]
        }
    })
}

fn names(all: &[String], chosen: &[usize], what: &str) -> String {
    let shown: Vec<&str> = chosen.iter().take(6).map(|i| all[*i].as_str()).collect();
    let more = chosen.len().saturating_sub(shown.len());
    let plural = if chosen.len() == 1 { "" } else { "s" };
    if more > 0 {
        format!(
            "{} {what}{plural} ({}, and {more} more)",
            chosen.len(),
            shown.join(", ")
        )
    } else {
        format!("{what}{plural} {}", shown.join(", "))
    }
}

fn direction(d: &Vector3<f64>) -> String {
    // Components that round to zero are written as 0.000, not -0.000.
    let u = d.normalize().map(|v| if v.abs() < 5e-4 { 0.0 } else { v });
    format!("({:.3}, {:.3}, {:.3})", u.x, u.y, u.z)
}

fn describe_one(
    net: &Network,
    layout: &Layout,
    points: &[Vector3<f64>],
    size: f64,
    v: &[f64],
) -> String {
    let shift: Vec<Vector3<f64>> = (0..points.len())
        .map(|p| displacement(layout, v, p))
        .collect();
    let largest = shift.iter().map(|d| d.norm()).fold(0.0, f64::max);
    let moved: Vec<usize> = (0..points.len())
        .filter(|p| shift[*p].norm() > MOVES * largest)
        .collect();
    // A station moves with the motion when its own parameters do.
    let stations: Vec<usize> = (0..layout.station.len())
        .filter(|s| {
            let start = layout.station[*s];
            (layout.station_unknowns(*s))
                .any(|i| v[i].abs() * if i - start < 3 { 1.0 } else { size } > MOVES * largest)
        })
        .collect();
    let whole = moved.len() + layout.fixed_points() == points.len()
        && stations.len() == layout.station.len();
    let of = if whole {
        "the whole network".to_string()
    } else {
        let mut parts = Vec::new();
        if !moved.is_empty() {
            parts.push(names(&net.point_names, &moved, "point"));
        }
        if !stations.is_empty() {
            parts.push(names(&net.station_names, &stations, "station"));
        }
        parts.join(" with ")
    };
    match moved.len() {
        0 => format!("{of}: a motion of the station's own parameters that no reading sees"),
        1 => format!(
            "{of}: it can move along {} (nothing measures it in that direction)",
            direction(&shift[moved[0]])
        ),
        _ => fit_motion(points, &moved, &shift).map_or_else(
            || format!("{of}: a deformation that no observation sees"),
            |m| format!("{of}: {m}"),
        ),
    }
}

/// The displacements of `moved` as a translation t, a rotation w about
/// their centroid c and a scale s (d = t + w x (x - c) + s (x - c)), in
/// words, or None when they are no such motion.
fn fit_motion(points: &[Vector3<f64>], moved: &[usize], shift: &[Vector3<f64>]) -> Option<String> {
    let (c, size) = centroid_spread(moved.iter().map(|p| &points[*p]));
    let size = size.max(1e-9);
    let mut a = DMatrix::<f64>::zeros(3 * moved.len(), 7);
    let mut b = DVector::<f64>::zeros(3 * moved.len());
    for (k, p) in moved.iter().enumerate() {
        // Rotation and scale columns in units of the spread, so that all seven are alike.
        let d = (points[*p] - c) / size;
        for (j, col) in motion_basis(&d, false, true).iter().enumerate() {
            for axis in 0..3 {
                a[(3 * k + axis, j)] = col[axis];
            }
        }
        for axis in 0..3 {
            b[3 * k + axis] = shift[*p][axis];
        }
    }
    let x = a.clone().svd(true, true).solve(&b, 1e-12).ok()?;
    if (&a * &x - &b).norm() > FITS * b.norm() {
        return None;
    }
    // Back to millimetres: rotation and scale per unit of the spread.
    let mut t = Vector3::new(x[0], x[1], x[2]);
    let w = Vector3::new(x[3], x[4], x[5]) / size;
    let s = x[6] / size;
    let top = t.norm().max(w.norm() * size).max(s.abs() * size);
    let (rotates, scales) = (w.norm() * size > 0.1 * top, s.abs() * size > 0.1 * top);
    // About which point: d = t + M (x - c) = M (x - o) + t_rest with
    // M = s I + [w]x; o on the axis (rotation) or the centre of the scale.
    let mut o = c;
    if scales {
        let m = Matrix3::identity() * s + skew(&w);
        if let Some(inv) = m.try_inverse() {
            o = c - inv * t;
            t = Vector3::zeros();
        }
    } else if rotates {
        o = c + w.cross(&t) / w.norm_squared();
        t = w * (t.dot(&w) / w.norm_squared());
    }
    // Rounded to the millimetre, without a sign on zero.
    let o = o.map(|v| v.round() + 0.0);
    let at = format!("({}, {}, {}) mm", o.x, o.y, o.z);
    let mut parts = Vec::new();
    if rotates {
        parts.push(format!(
            "a rotation about an axis along {} through {at}",
            direction(&w)
        ));
    }
    if scales {
        parts.push(format!(
            "a change of scale about {at} (no scale bar or fixed instrument scale fixes it)"
        ));
    }
    if t.norm() > 0.1 * top {
        parts.push(format!("a translation along {}", direction(&t)));
    }
    Some(parts.join(" and "))
}

#[cfg(test)]
mod tests {
    use super::fit_motion;
    use nalgebra::Vector3;

    fn grid() -> Vec<Vector3<f64>> {
        (0..27)
            .map(|i| Vector3::new((i % 3) as f64, ((i / 3) % 3) as f64, (i / 9) as f64) * 1000.0)
            .collect()
    }

    /// Displacement fields of known motions come back named with their
    /// axis, centre and direction.
    #[test]
    fn motions_are_named_with_their_axis_and_centre() {
        let pts = grid();
        let all: Vec<usize> = (0..pts.len()).collect();
        let o = Vector3::new(500.0, -2000.0, 300.0);
        let axis = Vector3::new(0.0, 0.6, 0.8);
        let rotation: Vec<_> = pts.iter().map(|x| 1e-6 * axis.cross(&(x - o))).collect();
        let text = fit_motion(&pts, &all, &rotation).unwrap();
        assert!(
            text.starts_with("a rotation about an axis along (0.000, 0.600, 0.800)"),
            "{text}"
        );
        // The axis passes through o: the point named is o moved along the axis.
        let named = o + axis * axis.dot(&(Vector3::new(1000.0, 1000.0, 1000.0) - o));
        let at = format!("({:.0}, {:.0}, {:.0}) mm", named.x, named.y, named.z);
        assert!(
            text.contains(&at) && !text.contains("translation"),
            "{text} vs {at}"
        );
        let scale: Vec<_> = pts.iter().map(|x| 1e-6 * (x - o)).collect();
        let text = fit_motion(&pts, &all, &scale).unwrap();
        assert_eq!(
            text,
            "a change of scale about (500, -2000, 300) mm (no scale bar or fixed instrument scale fixes it)"
        );
        let shift: Vec<_> = pts.iter().map(|_| Vector3::new(0.0, 0.0, 2.0)).collect();
        assert_eq!(
            fit_motion(&pts, &all, &shift).unwrap(),
            "a translation along (0.000, 0.000, 1.000)"
        );
        // A field no rigid or similarity motion makes.
        let bend: Vec<_> = pts
            .iter()
            .map(|x| Vector3::new(0.0, 0.0, (x.x / 1000.0).powi(2)))
            .collect();
        assert!(fit_motion(&pts, &all, &bend).is_none());
    }
}
