//! [LiZhaoLin2015]'s own indirect-adjustment iteration, eqs. (5)-(8), for the
//! affine model `L + e_L = (A + E_A) xi`, `xi = [s11..s33, t1, t2, t3]`.
//!
//! As the paper's note asks, `E_A` is driven by the 3N source-coordinate
//! errors `e_x` (each appears three times in `A`; the 0s and 1s are exact), so
//! the unknowns are `zeta = [d xi (12); d e_x (3N)]` and
//!
//! ```text
//! B = [[A + E_A0, D], [0, I]],   D = d(E_A xi0)/d e_x = blockdiag(S0)
//! L~ = [L - (A + E_A0) xi0; -e_x0],   P = diag(P_L, P_x)
//! zeta = (B^T P B)^-1 B^T P L~                                   (8)
//! ```
//!
//! It is dense in N and kept as the paper's method, to be compared with the
//! rigorous solution of `adjust.rs`, which reaches the same minimum in time
//! linear in N. Coordinates are centred first, as everywhere in metronet.

use super::{closed_form, geometry, mean, Model};
use crate::solve::{SolveReport, Termination};
use crate::{Error, Result};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// The result of [`fit_affine_indirect`].
#[derive(Clone, Debug)]
pub struct IndirectFit {
    pub matrix: Matrix3<f64>,
    pub translation: Vector3<f64>,
    /// eq. (9); `None` when dof = 0.
    pub sigma0: Option<f64>,
    /// Weighted sum of squares, `e_L^T P_L e_L + e_x^T P_x e_x`.
    pub cost: f64,
    /// Measured minus adjusted.
    pub residual_source: Vec<Vector3<f64>>,
    pub residual_target: Vec<Vector3<f64>>,
    pub report: SolveReport,
}

/// Affine fit by [LiZhaoLin2015] eqs. (5)-(8) with full 3x3 weights per point
/// (`source_cov`, `target_cov` in mm^2). Converged when no unknown (matrix
/// term, translation or source error in mm) changes by `tolerance` or more.
pub fn fit_affine_indirect(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    source_cov: &[Matrix3<f64>],
    target_cov: &[Matrix3<f64>],
    max_iterations: usize,
    tolerance: f64,
) -> Result<IndirectFit> {
    super::validate(source, target, Some(source_cov), Some(target_cov))?;
    let n = source.len();
    let (c_s, c_t) = (mean(source), mean(target));
    let x: Vec<_> = source.iter().map(|p| p - c_s).collect();
    let l: Vec<_> = target.iter().map(|p| p - c_t).collect();
    geometry::check(Model::Affine, &x)?;

    let (s0, t0) = closed_form::affine(&x, &l, &vec![1.0; n])?;
    let mut xi =
        DVector::from_iterator(12, s0.transpose().iter().copied().chain(t0.iter().copied()));
    let mut e_x = DVector::<f64>::zeros(3 * n);

    let m = 12 + 3 * n;
    let mut p = DMatrix::<f64>::zeros(6 * n, 6 * n);
    for i in 0..n {
        let wl = target_cov[i].cholesky().expect("validated").inverse();
        let wx = source_cov[i].cholesky().expect("validated").inverse();
        p.view_mut((3 * i, 3 * i), (3, 3)).copy_from(&wl);
        p.view_mut((3 * n + 3 * i, 3 * n + 3 * i), (3, 3))
            .copy_from(&wx);
    }
    let s_of = |xi: &DVector<f64>| Matrix3::from_row_slice(&xi.as_slice()[0..9]);
    // The rows of A + E_A for point i: [x^T 0 0 | 0 x^T 0 | 0 0 x^T | I].
    let design = |e_x: &DVector<f64>| {
        let mut a = DMatrix::<f64>::zeros(3 * n, 12);
        for i in 0..n {
            let xt = x[i] + e_x.fixed_rows::<3>(3 * i);
            for r in 0..3 {
                a.view_mut((3 * i + r, 3 * r), (1, 3))
                    .copy_from(&xt.transpose());
                a[(3 * i + r, 9 + r)] = 1.0;
            }
        }
        a
    };
    let lvec = DVector::from_iterator(3 * n, l.iter().flat_map(|v| v.iter().copied()));
    // The weighted sum of squares, e_L^T P_L e_L + e_x^T P_x e_x.
    let cost_of = |xi: &DVector<f64>, e_x: &DVector<f64>| {
        let mut e = DVector::<f64>::zeros(6 * n);
        e.rows_mut(0, 3 * n).copy_from(&(&design(e_x) * xi - &lvec));
        e.rows_mut(3 * n, 3 * n).copy_from(e_x);
        e.dot(&(&p * &e))
    };

    let mut iterations = 0;
    let mut converged = false;
    let mut history = Vec::new();
    while iterations < max_iterations {
        iterations += 1;
        let a = design(&e_x);
        let s = s_of(&xi);
        let mut b = DMatrix::<f64>::zeros(6 * n, m);
        b.view_mut((0, 0), (3 * n, 12)).copy_from(&a);
        for i in 0..n {
            b.view_mut((3 * i, 12 + 3 * i), (3, 3)).copy_from(&s);
        }
        b.view_mut((3 * n, 12), (3 * n, 3 * n)).fill_with_identity();
        let mut l_tilde = DVector::<f64>::zeros(6 * n);
        l_tilde.rows_mut(0, 3 * n).copy_from(&(&lvec - &a * &xi));
        l_tilde.rows_mut(3 * n, 3 * n).copy_from(&-&e_x);
        let btp = b.transpose() * &p;
        let normal = &btp * &b;
        let zeta = match normal.clone().cholesky() {
            Some(c) => c.solve(&(&btp * l_tilde)),
            None => {
                return Err(Error::SingularNormalMatrix {
                    rank: super::adjust::rank(&normal),
                    n: m,
                })
            }
        };
        xi += zeta.rows(0, 12);
        e_x += zeta.rows(12, 3 * n);
        history.push(cost_of(&xi, &e_x));
        // The paper stops on the change of the parameters alone; from a
        // least-squares start the first step moves mostly e_x, and the
        // parameters follow only in the next, so the whole step is tested.
        if zeta.amax() < tolerance {
            converged = true;
            break;
        }
    }

    let s = s_of(&xi);
    let t_centred = Vector3::new(xi[9], xi[10], xi[11]);
    let e_l = &design(&e_x) * &xi - &lvec;
    let cost = cost_of(&xi, &e_x);
    let dof = 3 * n - 12;
    Ok(IndirectFit {
        matrix: s,
        translation: c_t + t_centred - s * c_s,
        sigma0: (dof > 0).then(|| (cost / dof as f64).sqrt()),
        cost,
        residual_source: (0..n)
            .map(|i| -Vector3::from(e_x.fixed_rows::<3>(3 * i)))
            .collect(),
        residual_target: (0..n)
            .map(|i| -Vector3::from(e_l.fixed_rows::<3>(3 * i)))
            .collect(),
        report: SolveReport {
            termination: if converged {
                Termination::Converged
            } else {
                Termination::MaxIterations
            },
            iterations,
            cost_history: history,
        },
    })
}
