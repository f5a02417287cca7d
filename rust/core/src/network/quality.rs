//! The quality of an adjustment, from the blocks of the covariance the
//! selected inversion gives: redundancy numbers and normalised residuals
//! (Baarda's w), minimal detectable biases (internal reliability) and their
//! effect on the points (external reliability), scale-bar lengths and their
//! sigmas, the global test and the confidence ellipsoids.

use super::result::{BarResult, Ellipsoid, RowResult};
use super::rows::observed_points;
use super::solver::{Block, Linearised, Solver, MAX_BLOCK, NONE};
use super::types::Network;
use nalgebra::{DMatrix, Matrix3, Vector3};
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// The least redundancy at which something checks an observation (below
/// it, no minimal detectable bias).
pub const CHECKED_REDUNDANCY: f64 = 1e-3;

/// Every row's redundancy, w, MDB and its effect, from the cofactor
/// `q(a, b)` of unknowns a and b (0 where either is held); the blocks in
/// runs, one per thread (the solver's).
pub(super) fn row_results(
    net: &Network,
    solver: &Solver<'_>,
    lin: &Linearised,
    q: &(impl Fn(usize, usize) -> f64 + Sync),
    delta0: f64,
) -> Vec<RowResult> {
    let parts = crate::parallel::each(solver.runs(), |blocks| {
        block_results(net, solver, lin, q, delta0, blocks)
    });
    // Into the first part's buffer, grown once (not a second copy of all).
    let mut parts = parts.into_iter();
    let mut results = parts.next().unwrap_or_default();
    results.reserve_exact(solver.rows.len() - results.len());
    for part in parts {
        results.extend(part);
    }
    results
}

/// Every row's residual alone (reliability = false): no redundancy
/// number (NaN), w or MDB.
pub(super) fn residuals(solver: &Solver<'_>, lin: &Linearised) -> Vec<RowResult> {
    (solver.rows.iter().zip(&lin.residual))
        .map(|(row, &residual)| RowResult {
            kind: row.kind,
            measured: row.value,
            residual,
            sigma: row.sigma,
            redundancy: f64::NAN,
            w: None,
            mdb: None,
            mdb_effect_mm: None,
            weight_factor: 1.0,
        })
        .collect()
}

/// The row results of a run of consecutive blocks.
fn block_results(
    net: &Network,
    solver: &Solver<'_>,
    lin: &Linearised,
    q: &impl Fn(usize, usize) -> f64,
    delta0: f64,
    blocks: &[Block],
) -> Vec<RowResult> {
    let mut results = Vec::with_capacity(blocks.iter().map(|b| b.rows.len()).sum());
    for b in blocks {
        // The block's cofactors, looked up once for all its rows (each
        // pair once: Q is symmetric).
        let mut qb = [[0.0; MAX_BLOCK]; MAX_BLOCK];
        let idx = &b.idx[..b.k];
        for (a, &i) in idx.iter().enumerate() {
            for (c, &j) in idx.iter().enumerate().skip(a) {
                let v = q(i, j);
                (qb[a][c], qb[c][a]) = (v, v);
            }
        }
        for r in b.rows.clone() {
            let j = lin.row(b, r);
            // Q j^T, of which j Q j^T and the bias's move of the unknowns.
            let qj: [f64; MAX_BLOCK] =
                std::array::from_fn(|a| (0..b.k).map(|c| qb[a][c] * j[c]).sum());
            let jqj: f64 = (0..b.k).map(|a| j[a] * qj[a]).sum();
            let row = &solver.rows[r];
            let sigma = row.sigma;
            let redundancy = 1.0 - jqj / (sigma * sigma);
            let residual = lin.residual[r];
            let mdb = (redundancy > CHECKED_REDUNDANCY).then(|| delta0 * sigma / redundancy.sqrt());
            // The bias moves the unknowns by Q j^T mdb / sigma^2; its points' unknowns are in the block.
            let mdb_effect_mm = mdb.map(|m| {
                observed_points(net, row.kind)
                    .map(|p| {
                        let idx = solver.layout.point[p];
                        Vector3::from_fn(|axis, _| {
                            (0..b.k)
                                .find(|&a| idx[axis] != NONE && b.idx[a] == idx[axis])
                                .map_or(0.0, |a| qj[a] * m / (sigma * sigma))
                        })
                        .norm()
                    })
                    .fold(0.0, f64::max)
            });
            results.push(RowResult {
                kind: row.kind,
                measured: row.value,
                residual,
                sigma,
                redundancy,
                w: (redundancy > 1e-9).then(|| residual / (sigma * redundancy.sqrt())),
                mdb,
                mdb_effect_mm,
                weight_factor: 1.0,
            });
        }
    }
    results
}

/// The scale bars' adjusted lengths, errors and sigmas, from the points'
/// cofactor blocks and each bar's cross block.
pub(super) fn bars(
    net: &Network,
    points: &[Vector3<f64>],
    point_cofactor: &[Matrix3<f64>],
    bar_cofactor: &[Matrix3<f64>],
    variance: f64,
) -> Vec<BarResult> {
    net.scale_bars
        .iter()
        .zip(bar_cofactor)
        .map(|(bar, cross)| {
            let d = points[bar.point_b] - points[bar.point_a];
            let u = d.normalize();
            let q = point_cofactor[bar.point_a] + point_cofactor[bar.point_b]
                - cross
                - cross.transpose();
            BarResult {
                adjusted_mm: d.norm(),
                error_mm: d.norm() - bar.length_mm,
                // (NaN: no covariance; rounding below 0: 0)
                sigma_mm: match variance * u.dot(&(q * u)) {
                    v if v.is_nan() => v,
                    v => v.max(0.0).sqrt(),
                },
            }
        })
        .collect()
}

/// Every point's confidence ellipsoid at `confidence` (3 degrees of freedom).
pub(super) fn ellipsoids(covariance: &[Matrix3<f64>], confidence: f64) -> Vec<Ellipsoid> {
    let k3 = ChiSquared::new(3.0)
        .expect("3 dof")
        .inverse_cdf(confidence)
        .sqrt();
    covariance.iter().map(|c| Ellipsoid::of(c, k3)).collect()
}

/// The cofactor block of the given unknowns (NONE: held, zero), all pairs
/// on the pattern (a station's parameters).
pub(super) fn dense_block(q: &impl Fn(usize, usize) -> f64, idx: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(idx.len(), idx.len(), |r, c| q(idx[r], idx[c]))
}

/// The 3x3 cofactor blocks of the given unknowns (NONE: held, zero).
pub(super) fn block(q: &impl Fn(usize, usize) -> f64, a: &[usize], b: &[usize]) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| {
        if a[r] == NONE || b[c] == NONE {
            0.0
        } else {
            q(a[r], b[c])
        }
    })
}

#[cfg(test)]
mod tests {
    use super::Ellipsoid;
    use nalgebra::{Matrix3, Rotation3, Vector3};

    /// A covariance built from known axes and variances gives them back:
    /// semi-axes k sqrt(variance), largest first, and the axes up to sign,
    /// as a right-handed rotation.
    #[test]
    fn ellipsoid_recovers_its_axes() {
        let a = Rotation3::from_euler_angles(0.3, -0.7, 1.9).into_inner();
        let variances = Vector3::new(0.04, 9.0, 0.25);
        let cov = a * Matrix3::from_diagonal(&variances) * a.transpose();
        let e = Ellipsoid::of(&cov, 2.0);
        assert_eq!(
            e.semi_axes_mm.map(|v| (v * 1e12).round() / 1e12),
            [6.0, 1.0, 0.4]
        );
        for (k, j) in [(0, 1), (1, 2), (2, 0)] {
            let along = e.axes.column(k).dot(&a.column(j)).abs();
            assert!((along - 1.0).abs() < 1e-12, "axis {k}: {along}");
        }
        assert!((e.axes.determinant() - 1.0).abs() < 1e-12);
        let back = e.axes
            * Matrix3::from_diagonal(&Vector3::from(e.semi_axes_mm.map(|s| s * s / 4.0)))
            * e.axes.transpose();
        assert!((back - cov).norm() < 1e-12);
    }
}
