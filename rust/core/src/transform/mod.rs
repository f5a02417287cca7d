//! Station transformation: the best fit of `target = S source + T` between two
//! point sets measured in two instrument frames ([`crate::conventions`]),
//! for the models rigid, similarity and affine, by LS, WLS and WTLS.
//!
//! * `ls`: errors in the target only, unit weights;
//! * `wls`: errors in the target only, weighted by the target covariances;
//! * `wtls`: errors in both frames with a full 3x3 covariance per point on each
//!   side (errors-in-variables, [LiZhaoLin2015]), solved rigorously
//!   (`adjust.rs`).
//!
//! Coordinates are centred on their centroids before solving and the
//! translation and its covariance are carried back afterwards.

mod adjust;
mod closed_form;
pub(crate) mod geometry;
mod indirect;
mod params;
mod settings;
mod snooping;

pub use crate::solve::{SolveReport, Termination};
pub use geometry::DEGENERACY_RATIO;
pub use indirect::{fit_affine_indirect, IndirectFit};
pub use settings::{specs, TransformSettings};
pub use snooping::{fit_with_snooping, PointTest, Snooped};

use crate::{Error, InputProblem, Result};
use adjust::{Problem, Solution};
use nalgebra::{DMatrix, Matrix3, SMatrix, Vector3};
use params::{Affine, Parametrisation, Rigid, Similarity};

crate::choice! {
    /// The transformation model.
    pub enum Model: "model" {
        /// Rotation and translation, 6 parameters.
        Rigid = "rigid",
        /// Rotation, translation and one scale, 7 parameters.
        Similarity = "similarity",
        /// A general 3x3 matrix and translation, 12 parameters.
        Affine = "affine",
    }
}

impl Model {
    pub fn parameter_count(&self) -> usize {
        self.parameter_names().len()
    }
    /// Names in the order of the covariance matrix (see `params.rs`).
    pub fn parameter_names(&self) -> &'static [&'static str] {
        match self {
            Model::Rigid => &["tx", "ty", "tz", "wx", "wy", "wz"],
            Model::Similarity => &["tx", "ty", "tz", "wx", "wy", "wz", "s"],
            Model::Affine => &[
                "s11", "s12", "s13", "s21", "s22", "s23", "s31", "s32", "s33", "tx", "ty", "tz",
            ],
        }
    }
    /// The fewest points that can determine the model: three off a line for a
    /// rotation, four off a plane for a general matrix.
    pub fn min_points(&self) -> usize {
        match self {
            Model::Rigid | Model::Similarity => 3,
            Model::Affine => 4,
        }
    }
}

crate::choice! {
    /// How the errors are modelled.
    pub enum Method: "method" {
        /// Errors in the target only, unit weights.
        Ls = "ls",
        /// Errors in the target only, weighted by the target covariances.
        Wls = "wls",
        /// Errors in both frames (errors-in-variables).
        Wtls = "wtls",
    }
}

#[derive(Clone, Copy, Debug)]
pub struct Options {
    pub max_iterations: usize,
    /// Largest dimensionless parameter step at convergence (translations over
    /// the point spread, angles in radians, scale and matrix terms as such).
    pub tolerance: f64,
    /// For the global test.
    pub confidence: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_iterations: 100,
            tolerance: 1e-12,
            confidence: 0.95,
        }
    }
}

#[derive(Clone, Debug)]
enum Params {
    Rigid(Rigid),
    Similarity(Similarity),
    Affine(Affine),
}

/// A transformation `target = matrix * source + translation` with the
/// covariance of its parameters (order: [`Model::parameter_names`]).
#[derive(Clone, Debug)]
pub struct Transform {
    params: Params,
    pub covariance: DMatrix<f64>,
}

fn dyn_jacobian<const P: usize, M: Parametrisation<P>>(m: &M, x: &Vector3<f64>) -> DMatrix<f64> {
    DMatrix::from_column_slice(3, P, m.jacobian(x).as_slice())
}

impl Transform {
    pub fn rigid(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Transform {
        Transform::without_covariance(Params::Rigid(Rigid {
            rotation,
            translation,
        }))
    }
    pub fn similarity(scale: f64, rotation: Matrix3<f64>, translation: Vector3<f64>) -> Transform {
        Transform::without_covariance(Params::Similarity(Similarity {
            rotation,
            scale,
            translation,
        }))
    }
    pub fn affine(matrix: Matrix3<f64>, translation: Vector3<f64>) -> Transform {
        Transform::without_covariance(Params::Affine(Affine {
            matrix,
            translation,
        }))
    }
    fn without_covariance(params: Params) -> Transform {
        let mut t = Transform {
            params,
            covariance: DMatrix::zeros(0, 0),
        };
        let p = t.model().parameter_count();
        t.covariance = DMatrix::zeros(p, p);
        t
    }
    /// Attach a parameter covariance (order: [`Model::parameter_names`]).
    pub fn with_covariance(mut self, covariance: DMatrix<f64>) -> Result<Transform> {
        let p = self.model().parameter_count();
        if covariance.shape() != (p, p) {
            return Err(Error::ShapeMismatch {
                what: format!(
                    "{} parameter covariance rows and columns",
                    self.model().as_str()
                ),
                expected: p,
                got: covariance.nrows(),
            });
        }
        self.covariance = covariance;
        Ok(self)
    }

    pub fn model(&self) -> Model {
        match self.params {
            Params::Rigid(_) => Model::Rigid,
            Params::Similarity(_) => Model::Similarity,
            Params::Affine(_) => Model::Affine,
        }
    }
    /// `S`.
    pub fn matrix(&self) -> Matrix3<f64> {
        match &self.params {
            Params::Rigid(m) => m.matrix(),
            Params::Similarity(m) => m.matrix(),
            Params::Affine(m) => m.matrix(),
        }
    }
    pub fn translation(&self) -> Vector3<f64> {
        match &self.params {
            Params::Rigid(m) => m.translation(),
            Params::Similarity(m) => m.translation(),
            Params::Affine(m) => m.translation(),
        }
    }
    /// `R`, for the rigid and similarity models.
    pub fn rotation(&self) -> Option<Matrix3<f64>> {
        match &self.params {
            Params::Rigid(m) => Some(m.rotation),
            Params::Similarity(m) => Some(m.rotation),
            Params::Affine(_) => None,
        }
    }
    /// `s`: 1 for rigid, the cube root of `det S` for affine.
    pub fn scale(&self) -> f64 {
        match &self.params {
            Params::Rigid(_) => 1.0,
            Params::Similarity(m) => m.scale,
            Params::Affine(m) => m.matrix.determinant().cbrt(),
        }
    }

    fn jacobian(&self, x: &Vector3<f64>) -> DMatrix<f64> {
        match &self.params {
            Params::Rigid(m) => dyn_jacobian(m, x),
            Params::Similarity(m) => dyn_jacobian(m, x),
            Params::Affine(m) => dyn_jacobian(m, x),
        }
    }

    /// Carry source-frame points into the target frame with their covariance:
    /// `Sigma_y = J Sigma_params J^T + S Sigma_x S^T` (first order; the points
    /// are independent of the points the transformation was fitted on).
    pub fn apply(
        &self,
        points: &[Vector3<f64>],
        covariance: Option<&[Matrix3<f64>]>,
    ) -> Result<PointsWithCovariance> {
        if let Some(c) = covariance {
            check_len("point covariances", points.len(), c.len())?;
        }
        let mut problems = Vec::new();
        for (i, x) in points.iter().enumerate() {
            if !x.iter().all(|v| v.is_finite()) {
                problems.push(InputProblem::at(
                    "points",
                    i,
                    None,
                    "coordinates are not finite",
                ));
            }
            if covariance.is_some_and(|c| !c[i].iter().all(|v| v.is_finite())) {
                problems.push(InputProblem::at("points covariance", i, None, "not finite"));
            }
        }
        Error::check(std::mem::take(&mut problems))?;
        let (s, t) = (self.matrix(), self.translation());
        let mut out = Vec::with_capacity(points.len());
        let mut cov = Vec::with_capacity(points.len());
        for (i, x) in points.iter().enumerate() {
            out.push(s * x + t);
            let j = self.jacobian(x);
            let from_params = &j * &self.covariance * j.transpose();
            let mut c = Matrix3::from_iterator(from_params.iter().copied());
            if let Some(pc) = covariance {
                c += s * pc[i] * s.transpose();
            }
            if !(out[i].iter().chain(c.iter()).all(|v| v.is_finite())) {
                problems.push(InputProblem::at(
                    "points",
                    i,
                    None,
                    "so far out that its transformed coordinates or their covariance overflow",
                ));
            }
            cov.push(c);
        }
        Error::check(problems)?;
        Ok((out, cov))
    }
}

/// Points and their 3x3 covariances, as [`Transform::apply`] returns them.
pub type PointsWithCovariance = (Vec<Vector3<f64>>, Vec<Matrix3<f64>>);

/// The result of [`fit`].
#[derive(Clone, Debug)]
pub struct Fit {
    pub transform: Transform,
    pub method: Method,
    /// A-posteriori standard deviation of unit weight; `None` when dof = 0.
    pub sigma0: Option<f64>,
    pub dof: usize,
    /// Weighted sum of squared residuals.
    pub cost: f64,
    /// Measured minus adjusted, per point (zero where the source is exact).
    pub residual_source: Vec<Vector3<f64>>,
    pub residual_target: Vec<Vector3<f64>>,
    /// Per point, the outlier test statistic of its misclosure
    /// (`snooping.rs`); `None` where the fit leaves the point unchecked.
    pub point_test: Vec<Option<f64>>,
    /// Per point, its redundancy (they sum to dof).
    pub point_redundancy: Vec<f64>,
    pub report: SolveReport,
    /// The chi-square test of `cost` with `dof` (none when dof = 0): with
    /// the stated uncertainties right, it passes at the confidence.
    pub global_test: Option<crate::statistics::GlobalTest>,
}

fn check_len(what: &str, expected: usize, got: usize) -> Result<()> {
    if expected == got {
        Ok(())
    } else {
        Err(Error::ShapeMismatch {
            what: what.to_string(),
            expected,
            got,
        })
    }
}

/// Every non-finite coordinate and every covariance that is not symmetric
/// positive definite, located.
fn validate(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    source_cov: Option<&[Matrix3<f64>]>,
    target_cov: Option<&[Matrix3<f64>]>,
) -> Result<()> {
    check_len("target points", source.len(), target.len())?;
    let mut problems = Vec::new();
    let mut problem = |field: &str, index: usize, reason: String| {
        problems.push(InputProblem::at(field, index, None, reason))
    };
    for (field, pts) in [("source", source), ("target", target)] {
        for (i, p) in pts.iter().enumerate() {
            if !p.iter().all(|v| v.is_finite()) {
                problem(
                    field,
                    i,
                    format!("coordinates are not finite: {:?}", p.as_slice()),
                );
            }
        }
    }
    for (field, cov) in [
        ("source covariance", source_cov),
        ("target covariance", target_cov),
    ] {
        let Some(cov) = cov else { continue };
        check_len(field, source.len(), cov.len())?;
        for (i, c) in cov.iter().enumerate() {
            if !c.iter().all(|v| v.is_finite()) {
                problem(field, i, "not finite".into());
            } else if c.diagonal().iter().any(|v| !(1e-24..=1e18).contains(v)) {
                problem(
                    field,
                    i,
                    "a variance outside 1e-24 to 1e18 mm^2 (a standard deviation of 1e-12 mm to 1e9 mm)"
                        .into(),
                );
            } else if (c - c.transpose()).abs().max() > 1e-12 * c.abs().max() {
                problem(field, i, "not symmetric".into());
            } else if c.cholesky().is_none() {
                problem(field, i, "not positive definite".into());
            }
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(Error::InvalidInput { problems })
    }
}

fn mean(points: &[Vector3<f64>]) -> Vector3<f64> {
    points.iter().sum::<Vector3<f64>>() / points.len() as f64
}

/// Fit `target = S source + T`. Covariances are 3x3 per point in mm^2; a side
/// without covariances gets unit weights (sigma = 1 mm). `ls` ignores the
/// covariances, `wls` uses only the target's.
pub fn fit(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    source_cov: Option<&[Matrix3<f64>]>,
    target_cov: Option<&[Matrix3<f64>]>,
    model: Model,
    method: Method,
    options: &Options,
) -> Result<Fit> {
    validate(source, target, source_cov, target_cov)?;
    let (c_s, c_t) = (mean(source), mean(target));
    let src: Vec<_> = source.iter().map(|x| x - c_s).collect();
    let tgt: Vec<_> = target.iter().map(|x| x - c_t).collect();
    geometry::check(model, &src)?;

    let unit = vec![Matrix3::identity(); source.len()];
    let target_cov = match method {
        Method::Ls => None,
        Method::Wls | Method::Wtls => target_cov,
    };
    let source_cov = (method == Method::Wtls).then(|| source_cov.unwrap_or(&unit));
    let spread = (src.iter().map(|x| x.norm_squared()).sum::<f64>() / src.len() as f64).sqrt();
    let problem = Problem {
        source: &src,
        target: &tgt,
        source_cov,
        target_cov: target_cov.unwrap_or(&unit),
        spread,
    };

    // Scalar weights for the closed-form start: the inverse mean variance.
    let scalar: Vec<f64> = (0..src.len())
        .map(|i| {
            let var =
                target_cov.map_or(3.0, |c| c[i].trace()) + source_cov.map_or(0.0, |c| c[i].trace());
            3.0 / var
        })
        .collect();
    let (max_it, tol) = (options.max_iterations, options.tolerance);
    let centring = Centring {
        c_s,
        c_t,
        problem: &problem,
        method,
        confidence: options.confidence,
    };
    match model {
        Model::Rigid => {
            let (rotation, _, translation) = closed_form::umeyama(&src, &tgt, &scalar, false);
            let sol = problem.solve(
                Rigid {
                    rotation,
                    translation,
                },
                max_it,
                tol,
            )?;
            centring.finish(sol, Params::Rigid)
        }
        Model::Similarity => {
            let (rotation, scale, translation) = closed_form::umeyama(&src, &tgt, &scalar, true);
            let sol = problem.solve(
                Similarity {
                    rotation,
                    scale,
                    translation,
                },
                max_it,
                tol,
            )?;
            centring.finish(sol, Params::Similarity)
        }
        Model::Affine => {
            let (matrix, translation) = closed_form::affine(&src, &tgt, &scalar)?;
            let sol = problem.solve(
                Affine {
                    matrix,
                    translation,
                },
                max_it,
                tol,
            )?;
            centring.finish(sol, Params::Affine)
        }
    }
}

/// What is needed to carry a centred solution back to the input frames.
struct Centring<'a> {
    c_s: Vector3<f64>,
    c_t: Vector3<f64>,
    problem: &'a Problem<'a>,
    method: Method,
    confidence: f64,
}

impl Centring<'_> {
    fn finish<const P: usize, M: Parametrisation<P>>(
        &self,
        sol: Solution<P, M>,
        wrap: impl Fn(M) -> Params,
    ) -> Result<Fit> {
        let n = self.problem.source.len();
        let dof = 3 * n - P;
        let cost = sol.cost;
        let sigma0 = (dof > 0).then(|| (cost / dof as f64).sqrt());
        let cofactor = sol
            .normal
            .cholesky()
            .ok_or_else(|| adjust::singular(&sol.normal))?
            .inverse();
        // T = c_t + t' - S c_s, so dT/dparams = jacobian(-c_s) (see params.rs).
        let mut params = sol.params;
        let mut carry = SMatrix::<f64, P, P>::identity();
        let ti = M::TRANSLATION_INDEX;
        carry
            .fixed_view_mut::<3, P>(ti, 0)
            .copy_from(&params.jacobian(&-self.c_s));
        let variance_factor = sigma0.map_or(1.0, |s| s * s);
        let covariance = carry * cofactor * carry.transpose() * variance_factor;
        let s = params.matrix();
        let t_centred = params.translation();
        params.set_translation(self.c_t + t_centred - s * self.c_s);

        let residual_source = (0..n)
            .map(|i| self.problem.source[i] - sol.true_source[i])
            .collect();
        let residual_target = (0..n)
            .map(|i| self.problem.target[i] - sol.true_target[i])
            .collect();
        Ok(Fit {
            transform: Transform {
                params: wrap(params),
                covariance: DMatrix::from_column_slice(P, P, covariance.as_slice()),
            },
            method: self.method,
            sigma0,
            dof,
            cost,
            residual_source,
            residual_target,
            point_test: sol.point_test,
            point_redundancy: sol.point_redundancy,
            report: sol.report,
            global_test: (dof > 0)
                .then(|| crate::statistics::global_test(cost, dof, self.confidence)),
        })
    }
}

#[cfg(test)]
mod tests;
