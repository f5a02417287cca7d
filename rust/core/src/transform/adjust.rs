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
//! and a dense P x P block for the parameters. Eliminating the point blocks
//! (Schur complement) leaves, by the Woodbury identity,
//!
//! ```text
//! N = sum G_i^T M_i G_i,   b = -sum G_i^T M_i r_i,
//! M_i = (Sigma_X,i + S Sigma_x,i S^T)^-1,   r_i = S x_i + T - X_i,
//! ```
//!
//! with `G_i = d(S xi + T)/d(params)` at the true point. After each parameter
//! step every `xi_i` is put at its optimum for the new parameters, which has
//! the closed form `xi_i = x_i - Sigma_x,i S^T M_i r_i` because the model is
//! linear in `xi`; there `W_X f_t = M r`, and the cost is `sum r^T M r`.
//! So one 3x3 inverse per point and evaluation serves the cost, the true
//! points and the normal equations, and the work is linear in the number of
//! points.
//!
//! This is the Gauss-Helmert model's solution (Schaffrin & Wieser 2008's
//! WTLS with a general weight matrix); [LiZhaoLin2015] eqs. (5)-(8) reach the
//! same minimum by another route (`indirect.rs`).

use super::params::Parametrisation;
use crate::solve::{SolveReport, Termination};
use crate::{Error, Result};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Centred observations and their covariances.
pub(crate) struct Problem<'a> {
    pub source: &'a [Vector3<f64>],
    pub target: &'a [Vector3<f64>],
    /// `None`: the source is taken as exact (LS, WLS).
    pub source_cov: Option<&'a [Matrix3<f64>]>,
    pub target_cov: &'a [Matrix3<f64>],
    /// RMS distance of the source points from their centroid, for
    /// dimensionless step sizes.
    pub spread: f64,
}

pub(crate) struct Solution<const P: usize, M> {
    pub params: M,
    /// The adjusted (true) source points; equal to the observed ones without
    /// source errors.
    pub true_source: Vec<Vector3<f64>>,
    /// The adjusted target points, `S xi + T`.
    pub true_target: Vec<Vector3<f64>>,
    pub cost: f64,
    /// The reduced normal matrix at the solution (inverse: cofactor matrix).
    pub normal: SMatrix<f64, P, P>,
    /// Per point: the outlier test statistic `r^T Q_r^-1 r` of its
    /// misclosure `r = S x + T - X` (chi-square with 3 degrees of freedom
    /// under the stated weights), `None` where the fit leaves no redundancy.
    pub point_test: Vec<Option<f64>>,
    /// Per point: its share of the degrees of freedom, `trace(Q_r M)`.
    pub point_redundancy: Vec<f64>,
    pub report: SolveReport,
}

/// Everything that depends only on the parameters.
struct Evaluation {
    true_source: Vec<Vector3<f64>>,
    /// `M_i`, the weight of the misclosure.
    weight: Vec<Matrix3<f64>>,
    /// `M_i r_i`.
    weighted_misclosure: Vec<Vector3<f64>>,
    cost: f64,
}

impl Problem<'_> {
    fn evaluate<const P: usize, M: Parametrisation<P>>(&self, m: &M) -> Result<Evaluation> {
        let (s, t) = (m.matrix(), m.translation());
        let n = self.source.len();
        let mut e = Evaluation {
            true_source: Vec::with_capacity(n),
            weight: Vec::with_capacity(n),
            weighted_misclosure: Vec::with_capacity(n),
            cost: 0.0,
        };
        for i in 0..n {
            let x = &self.source[i];
            let r = s * x + t - self.target[i];
            let mut q = self.target_cov[i];
            if let Some(cs) = self.source_cov {
                q += s * cs[i] * s.transpose();
            }
            // Q is SPD (an SPD and a PSD matrix), unless rounding has spoilt
            // it: covariances of magnitudes far apart.
            let w = q
                .cholesky()
                .ok_or_else(|| Error::InvalidInput {
                    problems: vec![crate::InputProblem::at(
                        "target covariance",
                        i,
                        None,
                        "with the source's carried across, no longer positive definite: the covariances \
                         differ too much in magnitude",
                    )],
                })?
                .inverse();
            let wr = w * r;
            e.cost += r.dot(&wr);
            e.true_source.push(match self.source_cov {
                Some(cs) => x - cs[i] * s.transpose() * wr,
                None => *x,
            });
            e.weight.push(w);
            e.weighted_misclosure.push(wr);
        }
        Ok(e)
    }

    /// Reduced normal matrix and right-hand side.
    fn normal_equations<const P: usize, M: Parametrisation<P>>(
        &self,
        m: &M,
        e: &Evaluation,
    ) -> (SMatrix<f64, P, P>, SVector<f64, P>) {
        let mut n = SMatrix::<f64, P, P>::zeros();
        let mut b = SVector::<f64, P>::zeros();
        for i in 0..e.true_source.len() {
            let g = m.jacobian(&e.true_source[i]);
            let gw = g.transpose() * e.weight[i];
            n += gw * g;
            b -= g.transpose() * e.weighted_misclosure[i];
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
        let mut e = self.evaluate(&m)?;
        let mut termination = Termination::MaxIterations;
        let mut iterations = 0;
        let mut history = vec![e.cost];
        while iterations < max_iterations {
            iterations += 1;
            let (n, b) = self.normal_equations(&m, &e);
            let step = n.cholesky().ok_or_else(|| singular(&n))?.solve(&b);
            // Step halving keeps the cost from rising far from the solution.
            let mut scale = 1.0;
            let accepted = loop {
                let mut trial = m.clone();
                trial.update(&(step * scale));
                let trial_e = self.evaluate(&trial)?;
                if trial_e.cost <= e.cost * (1.0 + 1e-12) + f64::MIN_POSITIVE {
                    break Some((trial, trial_e));
                }
                scale *= 0.5;
                if scale < 1e-6 {
                    break None;
                }
            };
            let size = m.step_size(&step, self.spread);
            match accepted {
                Some((trial, trial_e)) => {
                    (m, e) = (trial, trial_e);
                    history.push(e.cost);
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
        m.tidy();
        let e = self.evaluate(&m)?;
        let (normal, _) = self.normal_equations(&m, &e);
        let (s, t) = (m.matrix(), m.translation());
        let true_target = e.true_source.iter().map(|xi| s * xi + t).collect();
        let (point_test, point_redundancy) = self.point_tests(&m, &e, &normal)?;
        Ok(Solution {
            params: m,
            true_source: e.true_source,
            true_target,
            cost: e.cost,
            normal,
            point_test,
            point_redundancy,
            report: SolveReport {
                termination,
                iterations,
                cost_history: history,
            },
        })
    }
}

impl Problem<'_> {
    /// Every point's outlier test and redundancy: the misclosure's cofactor
    /// is `Q_r = M^-1 - G N^-1 G^T` (the point's 3x3 block), and a bias of
    /// the point shows in `T = r^T Q_r^-1 r` (Baarda's test for a 3-vector).
    fn point_tests<const P: usize, M: Parametrisation<P>>(
        &self,
        m: &M,
        e: &Evaluation,
        normal: &SMatrix<f64, P, P>,
    ) -> Result<(Vec<Option<f64>>, Vec<f64>)> {
        let cofactor = normal.cholesky().ok_or_else(|| singular(normal))?.inverse();
        let (s, t) = (m.matrix(), m.translation());
        let mut tests = Vec::with_capacity(e.weight.len());
        let mut redundancy = Vec::with_capacity(e.weight.len());
        for i in 0..e.weight.len() {
            let g = m.jacobian(&e.true_source[i]);
            let mut sigma = self.target_cov[i];
            if let Some(cs) = self.source_cov {
                sigma += s * cs[i] * s.transpose();
            }
            let q = sigma - g * cofactor * g.transpose();
            let r = s * self.source[i] + t - self.target[i];
            redundancy.push((q * e.weight[i]).trace());
            // A Cholesky pivot below about 1e-6 of the point's own variance:
            // the fit leaves it (nearly) nothing to check.
            let floor = 1e-6 * sigma.trace();
            tests.push(
                q.cholesky()
                    .filter(|c| c.l_dirty().diagonal().iter().all(|d| d * d > floor))
                    .map(|c| r.dot(&c.solve(&r))),
            );
        }
        Ok((tests, redundancy))
    }
}

/// The error for a normal matrix that Cholesky cannot factorise, with its
/// numerical rank.
pub(crate) fn singular<const P: usize>(n: &SMatrix<f64, P, P>) -> Error {
    let rank = rank(&nalgebra::DMatrix::from_column_slice(P, P, n.as_slice()));
    Error::SingularNormalMatrix { rank, n: P }
}

/// The numerical rank of a matrix: its singular values above 1e-12 of the largest.
pub(crate) fn rank(m: &nalgebra::DMatrix<f64>) -> usize {
    let sv = m.singular_values();
    let largest = sv.max();
    sv.iter().filter(|v| **v > largest * 1e-12).count()
}
