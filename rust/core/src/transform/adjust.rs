//! The iterated least-squares fit of `target = S source + T` on centred
//! coordinates, with or without errors in the source points.
//!
//! With errors in both frames (WTLS, the errors-in-variables model) the
//! unknowns are the parameters and the true source points `xi_i`. The
//! residuals per point are
//!
//! ```text
//! f_s = xi_i - x_i              weight W_x,i = Sigma_x,i^-1
//! f_t = S xi_i + T - X_i        weight W_X,i = Sigma_X,i^-1
//! ```
//!
//! and the normal equations have an arrow structure: one 3x3 block per point
//! and a dense P x P block for the parameters. Each iteration eliminates the
//! point blocks (Schur complement), so the cost is linear in the number of
//! points, solves for the parameter step and then puts every `xi_i` at its
//! optimum for the new parameters, which has the closed form
//! `(W_x + S^T W_X S) xi = W_x x + S^T W_X (X - T)` because the model is linear
//! in `xi`. At that optimum the point rows of the gradient vanish, so the
//! reduced right-hand side is the parameter gradient alone.
//!
//! This is the Gauss-Helmert model's solution (Schaffrin & Wieser 2008's
//! WTLS with a general weight matrix); [LiZhaoLin2015] eqs. (5)-(8) reach the
//! same minimum by another route (`indirect.rs`).

use super::params::Parametrisation;
use crate::{Error, Result};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Centred observations and their weights (inverse covariances).
pub(crate) struct Problem<'a> {
    pub source: &'a [Vector3<f64>],
    pub target: &'a [Vector3<f64>],
    /// `None`: the source is taken as exact (LS, WLS).
    pub source_weight: Option<&'a [Matrix3<f64>]>,
    pub target_weight: &'a [Matrix3<f64>],
    /// RMS distance of the source points from their centroid, for
    /// dimensionless step sizes.
    pub spread: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Termination {
    /// The last step was below the tolerance.
    Converged,
    /// The cost could not be reduced along a step that was already below the
    /// square root of the tolerance: the solution is at the limit of
    /// floating-point resolution.
    NoFurtherDecrease,
    /// The cost could not be reduced along a large step.
    LineSearchFailed,
    MaxIterations,
}

impl Termination {
    pub fn as_str(&self) -> &'static str {
        match self {
            Termination::Converged => "converged",
            Termination::NoFurtherDecrease => "no_further_decrease",
            Termination::LineSearchFailed => "line_search_failed",
            Termination::MaxIterations => "max_iterations",
        }
    }
    pub fn is_usable(&self) -> bool {
        matches!(
            self,
            Termination::Converged | Termination::NoFurtherDecrease
        )
    }
}

pub(crate) struct Solution<const P: usize, M> {
    pub params: M,
    /// The adjusted (true) source points; equal to the observed ones without
    /// source errors.
    pub true_source: Vec<Vector3<f64>>,
    pub cost: f64,
    /// The reduced normal matrix at the solution (inverse: cofactor matrix).
    pub normal: SMatrix<f64, P, P>,
    pub iterations: usize,
    pub termination: Termination,
}

impl Problem<'_> {
    /// The best true source points for given parameters, and the cost there.
    fn true_source<const P: usize, M: Parametrisation<P>>(
        &self,
        m: &M,
    ) -> (Vec<Vector3<f64>>, f64) {
        let (s, t) = (m.matrix(), m.translation());
        let mut cost = 0.0;
        let xi = (0..self.source.len())
            .map(|i| {
                let (x, y, wt) = (&self.source[i], &self.target[i], &self.target_weight[i]);
                let xi = match self.source_weight {
                    Some(ws) => {
                        let u = ws[i] + s.transpose() * wt * s;
                        let rhs = ws[i] * x + s.transpose() * wt * (y - t);
                        // U is SPD as a sum of an SPD and a PSD matrix.
                        u.cholesky().expect("SPD point block").solve(&rhs)
                    }
                    None => *x,
                };
                let (fs, ft) = (xi - x, s * xi + t - y);
                cost += ft.dot(&(wt * ft));
                if let Some(ws) = self.source_weight {
                    cost += fs.dot(&(ws[i] * fs));
                }
                xi
            })
            .collect();
        (xi, cost)
    }

    /// Reduced normal matrix and right-hand side at the given parameters and
    /// optimal true points.
    fn normal_equations<const P: usize, M: Parametrisation<P>>(
        &self,
        m: &M,
        xi: &[Vector3<f64>],
    ) -> (SMatrix<f64, P, P>, SVector<f64, P>) {
        let (s, t) = (m.matrix(), m.translation());
        let mut n = SMatrix::<f64, P, P>::zeros();
        let mut b = SVector::<f64, P>::zeros();
        for (i, xi) in xi.iter().enumerate() {
            let wt = &self.target_weight[i];
            let g = m.jacobian(xi);
            let ft = s * xi + t - self.target[i];
            let gw = g.transpose() * wt;
            n += gw * g;
            b -= gw * ft;
            if let Some(ws) = self.source_weight {
                let u = ws[i] + s.transpose() * wt * s;
                let c = gw * s; // P x 3 coupling block
                let u_inv_ct = u.cholesky().expect("SPD point block").solve(&c.transpose());
                n -= c * u_inv_ct;
            }
        }
        (n, b)
    }

    /// Iterate from `start` to the least-squares solution.
    pub fn solve<const P: usize, M: Parametrisation<P>>(
        &self,
        start: M,
        max_iterations: usize,
        tolerance: f64,
    ) -> Result<Solution<P, M>> {
        let mut m = start;
        let (mut xi, mut cost) = self.true_source(&m);
        let mut termination = Termination::MaxIterations;
        let mut iterations = 0;
        while iterations < max_iterations {
            iterations += 1;
            let (n, b) = self.normal_equations(&m, &xi);
            let step = n.cholesky().ok_or_else(|| singular(&n))?.solve(&b);
            // Step halving keeps the cost from rising far from the solution.
            let mut scale = 1.0;
            let accepted = loop {
                let mut trial = m.clone();
                trial.update(&(step * scale));
                let (trial_xi, trial_cost) = self.true_source(&trial);
                if trial_cost <= cost * (1.0 + 1e-12) + f64::MIN_POSITIVE {
                    break Some((trial, trial_xi, trial_cost));
                }
                scale *= 0.5;
                if scale < 1e-6 {
                    break None;
                }
            };
            let size = m.step_size(&step, self.spread);
            match accepted {
                Some((trial, trial_xi, trial_cost)) => {
                    (m, xi, cost) = (trial, trial_xi, trial_cost);
                }
                None => {
                    termination = if size < tolerance {
                        Termination::Converged
                    } else if size < tolerance.sqrt() {
                        Termination::NoFurtherDecrease
                    } else {
                        Termination::LineSearchFailed
                    };
                    break;
                }
            }
            if size < tolerance {
                termination = Termination::Converged;
                break;
            }
        }
        let (normal, _) = self.normal_equations(&m, &xi);
        Ok(Solution {
            params: m,
            true_source: xi,
            cost,
            normal,
            iterations,
            termination,
        })
    }
}

/// The error for a normal matrix that Cholesky cannot factorise, with its
/// numerical rank.
pub(crate) fn singular<const P: usize>(n: &SMatrix<f64, P, P>) -> Error {
    let sv = nalgebra::DMatrix::from_column_slice(P, P, n.as_slice()).singular_values();
    let largest = sv.max();
    let rank = sv.iter().filter(|v| **v > largest * 1e-12).count();
    Error::SingularNormalMatrix { rank, n: P }
}
