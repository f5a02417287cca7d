// The station transformation's binding (and Helmert's): numpy arrays to
// the core's points and covariances with shape checks, settings as (key,
// value) pairs, the fit back as arrays. Conversion only.

use crate::{
    core_error, matrices_to_numpy, report, rows_to_numpy, run, MatricesPy, RowsPy, Vec3Py,
};
use metronet_core::conventions::HelmertConvention;
use metronet_core::helmert::{Helmert, Similarity};
use metronet_core::options::Choice;
use metronet_core::transform::{self, Model, Transform, TransformSettings};
use nalgebra::{DMatrix, Matrix3, Vector3};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn points(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<Vector3<f64>>> {
    let v = a.as_array();
    if v.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected shape (N, 3), got {:?}",
            v.shape()
        )));
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| Vector3::new(r[0], r[1], r[2]))
        .collect())
}

pub(crate) fn matrices(a: &PyReadonlyArray3<'_, f64>, what: &str) -> PyResult<Vec<Matrix3<f64>>> {
    let v = a.as_array();
    if v.shape()[1..] != [3, 3] {
        return Err(PyValueError::new_err(format!(
            "{what}: expected shape (N, 3, 3), got {:?}",
            v.shape()
        )));
    }
    Ok(v.outer_iter()
        .map(|m| Matrix3::from_fn(|r, c| m[[r, c]]))
        .collect())
}

/// Covariances given as (N, 3, 3) matrices, or as (N, 3) standard
/// deviations (diagonal covariances, made here: no (N, 3, 3) array).
fn covariances(a: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Matrix3<f64>>> {
    if let Ok(m) = a.extract::<PyReadonlyArray3<'_, f64>>() {
        return matrices(&m, what);
    }
    let s = a.extract::<PyReadonlyArray2<'_, f64>>()?;
    let v = s.as_array();
    if v.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected shape (N, 3) or (N, 3, 3), got {:?}",
            v.shape()
        )));
    }
    Ok(v.outer_iter()
        .map(|r| Matrix3::from_diagonal(&Vector3::new(r[0] * r[0], r[1] * r[1], r[2] * r[2])))
        .collect())
}

fn matrix3(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Matrix3<f64>> {
    let v = a.as_array();
    if v.shape() != [3, 3] {
        return Err(PyValueError::new_err(format!(
            "{what}: expected shape (3, 3), got {:?}",
            v.shape()
        )));
    }
    Ok(Matrix3::from_fn(|r, c| v[[r, c]]))
}

fn vector3(a: &PyReadonlyArray1<'_, f64>, what: &str) -> PyResult<Vector3<f64>> {
    let v = a.as_array();
    if v.len() != 3 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected 3 values, got {}",
            v.len()
        )));
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

fn vec3<'py>(py: Python<'py>, v: &Vector3<f64>) -> Vec3Py<'py> {
    Array1::from_iter(v.iter().copied()).into_pyarray(py)
}

fn array(m: &Matrix3<f64>) -> Array2<f64> {
    Array2::from_shape_fn((3, 3), |(r, c)| m[(r, c)])
}

/// The result of a fit, held in Rust; numpy arrays are made when read, so a
/// caller pays only for what it uses.
#[pyclass(frozen, name = "TransformFit", module = "metronet._core")]
struct PyTransformFit {
    snooped: transform::Snooped,
}

#[pymethods]
impl PyTransformFit {
    /// Indices of the points the fit uses (all without snooping).
    #[getter]
    fn kept(&self) -> Vec<usize> {
        self.snooped.kept.clone()
    }
    /// Points removed by data snooping: (index, statistic, critical, round).
    #[getter]
    fn rejected(&self) -> Vec<(usize, f64, f64, usize)> {
        self.snooped
            .rejected
            .iter()
            .map(|r| (r.subject, r.statistic, r.critical, r.round))
            .collect()
    }
    /// Per kept point, the snooping statistic (chi-square or F; without
    /// snooping the chi-square form).
    #[getter]
    fn point_statistic(&self) -> Vec<Option<f64>> {
        self.snooped.statistic.clone()
    }
    /// The snooping test: "chi2(3)" or "F(3, dof-3)"; None without snooping.
    #[getter]
    fn test(&self) -> Option<&'static str> {
        self.snooped.test.map(|t| t.as_str())
    }
    #[getter]
    fn critical(&self) -> Option<f64> {
        self.snooped.critical
    }
    #[getter]
    fn point_redundancy(&self) -> Vec<f64> {
        self.snooped.fit.point_redundancy.clone()
    }
    #[getter]
    fn model(&self) -> &'static str {
        self.snooped.fit.transform.model().as_str()
    }
    #[getter]
    fn method(&self) -> &'static str {
        self.snooped.fit.method.as_str()
    }
    #[getter]
    fn matrix<'py>(&self, py: Python<'py>) -> RowsPy<'py> {
        array(&self.snooped.fit.transform.matrix()).into_pyarray(py)
    }
    #[getter]
    fn translation<'py>(&self, py: Python<'py>) -> Vec3Py<'py> {
        vec3(py, &self.snooped.fit.transform.translation())
    }
    #[getter]
    fn scale(&self) -> f64 {
        self.snooped.fit.transform.scale()
    }
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> Option<RowsPy<'py>> {
        self.snooped
            .fit
            .transform
            .rotation()
            .map(|r| array(&r).into_pyarray(py))
    }
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> RowsPy<'py> {
        let c = &self.snooped.fit.transform.covariance;
        Array2::from_shape_fn(c.shape(), |(r, k)| c[(r, k)]).into_pyarray(py)
    }
    #[getter]
    fn parameter_names(&self) -> Vec<&'static str> {
        self.snooped
            .fit
            .transform
            .model()
            .parameter_names()
            .to_vec()
    }
    #[getter]
    fn sigma0(&self) -> Option<f64> {
        self.snooped.fit.sigma0
    }
    #[getter]
    fn dof(&self) -> usize {
        self.snooped.fit.dof
    }
    #[getter]
    fn cost(&self) -> f64 {
        self.snooped.fit.cost
    }
    #[getter]
    fn residual_source<'py>(&self, py: Python<'py>) -> RowsPy<'py> {
        rows_to_numpy(py, &self.snooped.fit.residual_source)
    }
    #[getter]
    fn residual_target<'py>(&self, py: Python<'py>) -> RowsPy<'py> {
        rows_to_numpy(py, &self.snooped.fit.residual_target)
    }
    /// The solver's report: termination, iterations, usable, message, brief, cost_history.
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        report(py, &self.snooped.fit.report)
    }
    /// The global test (chi2, lower, upper, passed); None when dof = 0.
    #[getter]
    fn global_test<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.snooped
            .fit
            .global_test
            .map(|t| {
                let d = PyDict::new(py);
                d.set_item("chi2", t.chi2)?;
                d.set_item("lower", t.lower)?;
                d.set_item("upper", t.upper)?;
                d.set_item("passed", t.passed)?;
                Ok(d)
            })
            .transpose()
    }
}

/// Fit `target = S source + T`; `given`: the settings as (key, value).
#[pyfunction]
fn fit_transform<'py>(
    py: Python<'py>,
    source: PyReadonlyArray2<'py, f64>,
    target: PyReadonlyArray2<'py, f64>,
    source_cov: Option<Bound<'py, PyAny>>,
    target_cov: Option<Bound<'py, PyAny>>,
    given: Vec<(String, Bound<'py, PyAny>)>,
) -> PyResult<PyTransformFit> {
    let src = points(&source, "source")?;
    let tgt = points(&target, "target")?;
    let cs = source_cov
        .map(|c| covariances(&c, "source_cov"))
        .transpose()?;
    let ct = target_cov
        .map(|c| covariances(&c, "target_cov"))
        .transpose()?;
    let values = crate::options::given(&given)?;
    let s = TransformSettings::from_values(&values).map_err(|e| core_error(py, e))?;
    let snooped = run(py, || {
        transform::fit_with_snooping(
            &src,
            &tgt,
            cs.as_deref(),
            ct.as_deref(),
            s.model,
            s.method,
            &s.options,
            s.snooping,
        )
    })?;
    Ok(PyTransformFit { snooped })
}

/// Carry points through a transformation with propagated covariance.
#[pyfunction]
#[pyo3(signature = (model, matrix, translation, scale, covariance, points_, points_cov))]
#[allow(clippy::too_many_arguments)]
fn apply_transform<'py>(
    py: Python<'py>,
    model: &str,
    matrix: PyReadonlyArray2<'py, f64>,
    translation: PyReadonlyArray1<'py, f64>,
    scale: f64,
    covariance: PyReadonlyArray2<'py, f64>,
    points_: PyReadonlyArray2<'py, f64>,
    points_cov: Option<PyReadonlyArray3<'py, f64>>,
) -> PyResult<(RowsPy<'py>, MatricesPy<'py>)> {
    let model = Model::parse(model).map_err(|e| core_error(py, e))?;
    let m = matrix3(&matrix, "matrix")?;
    let t = vector3(&translation, "translation")?;
    let c = covariance.as_array();
    let cov = DMatrix::from_fn(c.nrows(), c.ncols(), |r, k| c[[r, k]]);
    let pts = points(&points_, "points")?;
    let pc = points_cov.map(|c| matrices(&c, "points_cov")).transpose()?;
    let (out, out_cov) = run(py, || {
        let base = match model {
            // For rigid and similarity `matrix` is the rotation R.
            Model::Rigid => Transform::rigid(m, t),
            Model::Similarity => Transform::similarity(scale, m, t),
            Model::Affine => Transform::affine(m, t),
        };
        // An empty covariance: the parameters taken as exact.
        let fitted = if cov.is_empty() {
            base
        } else {
            base.with_covariance(cov)?
        };
        fitted.apply(&pts, pc.as_deref())
    })?;
    Ok((rows_to_numpy(py, &out), matrices_to_numpy(py, &out_cov)))
}

/// [LiZhaoLin2015] eqs. (5)-(8) for the affine model.
#[pyfunction]
fn fit_affine_indirect<'py>(
    py: Python<'py>,
    source: PyReadonlyArray2<'py, f64>,
    target: PyReadonlyArray2<'py, f64>,
    source_cov: PyReadonlyArray3<'py, f64>,
    target_cov: PyReadonlyArray3<'py, f64>,
    max_iterations: usize,
    tolerance: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let src = points(&source, "source")?;
    let tgt = points(&target, "target")?;
    let cs = matrices(&source_cov, "source_cov")?;
    let ct = matrices(&target_cov, "target_cov")?;
    let f = run(py, || {
        transform::fit_affine_indirect(&src, &tgt, &cs, &ct, max_iterations, tolerance)
    })?;
    let d = PyDict::new(py);
    d.set_item("matrix", array(&f.matrix).into_pyarray(py))?;
    d.set_item("translation", vec3(py, &f.translation))?;
    d.set_item("sigma0", f.sigma0)?;
    d.set_item("cost", f.cost)?;
    d.set_item("residual_source", rows_to_numpy(py, &f.residual_source))?;
    d.set_item("residual_target", rows_to_numpy(py, &f.residual_target))?;
    d.set_item("report", report(py, &f.report)?)?;
    Ok(d)
}

/// Helmert parameters to (scale, matrix, translation).
#[pyfunction]
fn helmert_forward<'py>(
    py: Python<'py>,
    translation: PyReadonlyArray1<'py, f64>,
    rotation_rad: PyReadonlyArray1<'py, f64>,
    ds_ppm: f64,
    convention: &str,
    exact: bool,
) -> PyResult<(f64, RowsPy<'py>, Vec3Py<'py>)> {
    let h = Helmert {
        translation: vector3(&translation, "translation")?,
        rotation_rad: vector3(&rotation_rad, "rotation")?,
        ds_ppm,
        convention: HelmertConvention::parse(convention).map_err(|e| core_error(py, e))?,
        exact,
    };
    let s = h.forward();
    Ok((
        s.scale,
        array(&s.matrix).into_pyarray(py),
        vec3(py, &s.translation),
    ))
}

/// (scale, orthonormal matrix, translation) to Helmert parameters.
#[pyfunction]
fn helmert_inverse<'py>(
    py: Python<'py>,
    scale: f64,
    matrix: PyReadonlyArray2<'py, f64>,
    translation: PyReadonlyArray1<'py, f64>,
    convention: &str,
    exact: bool,
) -> PyResult<(Vec3Py<'py>, Vec3Py<'py>, f64)> {
    let sim = Similarity {
        scale,
        matrix: matrix3(&matrix, "matrix")?,
        translation: vector3(&translation, "translation")?,
    };
    let convention = HelmertConvention::parse(convention).map_err(|e| core_error(py, e))?;
    let h = Helmert::inverse(&sim, convention, exact);
    Ok((
        vec3(py, &h.translation),
        vec3(py, &h.rotation_rad),
        h.ds_ppm,
    ))
}

/// The rotation nearest a 3x3 matrix (its polar factor, det +1).
#[pyfunction]
fn nearest_rotation<'py>(
    py: Python<'py>,
    matrix: PyReadonlyArray2<'py, f64>,
) -> PyResult<RowsPy<'py>> {
    let m = matrix3(&matrix, "matrix")?;
    Ok(array(&metronet_core::conventions::orthonormalize(&m)).into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTransformFit>()?;
    for f in [
        wrap_pyfunction!(fit_transform, m)?,
        wrap_pyfunction!(apply_transform, m)?,
        wrap_pyfunction!(fit_affine_indirect, m)?,
        wrap_pyfunction!(helmert_forward, m)?,
        wrap_pyfunction!(helmert_inverse, m)?,
        wrap_pyfunction!(nearest_rotation, m)?,
    ] {
        m.add_function(f)?;
    }
    m.add("DEGENERACY_RATIO", transform::DEGENERACY_RATIO)?;
    Ok(())
}
