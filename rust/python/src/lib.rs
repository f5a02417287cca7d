// metronet._core: conversion between numpy and the core, error mapping and
// releasing the GIL; and the Excel adapter's writer (workbook.rs: tables to
// rust_xlsxwriter, the layout decided in Python). No mathematics here; may
// not be imported by the core.

use metronet_core::conventions::HelmertConvention;
use metronet_core::helmert::{Helmert, Similarity};
use metronet_core::transform::{self, Method, Model, Options, Transform};
use metronet_core::Error;
use nalgebra::{DMatrix, Matrix3, Vector3};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::panic::{catch_unwind, AssertUnwindSafe};

mod network;
mod target;
mod workbook;

pub(crate) type Vec3Py<'py> = Bound<'py, numpy::PyArray1<f64>>;
pub(crate) type RowsPy<'py> = Bound<'py, numpy::PyArray2<f64>>;
pub(crate) type MatricesPy<'py> = Bound<'py, numpy::PyArray3<f64>>;

/// Raise the `metronet.errors` class that matches a core error.
pub(crate) fn core_error(py: Python<'_>, e: Error) -> PyErr {
    let details = PyDict::new(py);
    let filled = (|| -> PyResult<()> {
        match &e {
            Error::InvalidInput { problems } => {
                let list: Vec<(String, usize, String)> = problems
                    .iter()
                    .map(|p| (p.field.clone(), p.index, p.reason.clone()))
                    .collect();
                details.set_item("problems", list)?;
            }
            Error::DatumDefect { free_motions } => {
                details.set_item("free_motions", free_motions.clone())?
            }
            Error::SingularNormalMatrix { rank, n } => {
                details.set_item("rank", rank)?;
                details.set_item("n", n)?;
            }
            Error::TooFewPoints { needed, given, .. } => {
                details.set_item("needed", needed)?;
                details.set_item("given", given)?;
            }
            Error::ShapeMismatch { .. } | Error::UnknownOption { .. } => {}
        }
        Ok(())
    })();
    let raised = filled.and_then(|_| {
        let exc = py
            .import("metronet.errors")?
            .call_method1("from_core", (e.kind(), e.to_string(), details))?;
        Ok(PyErr::from_value(exc))
    });
    raised.unwrap_or_else(|err| err)
}

/// Run core work without the GIL; a panic becomes `metronet.errors.InternalError`.
pub(crate) fn run<T: Send>(
    py: Python<'_>,
    work: impl FnOnce() -> Result<T, Error> + Send,
) -> PyResult<T> {
    let outcome = py.detach(|| catch_unwind(AssertUnwindSafe(work)));
    match outcome {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(core_error(py, e)),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown".into());
            let exc = py.import("metronet.errors")?.call_method1(
                "from_core",
                (
                    "Internal",
                    format!("internal error: {msg}"),
                    PyDict::new(py),
                ),
            )?;
            Err(PyErr::from_value(exc))
        }
    }
}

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

fn matrices(a: &PyReadonlyArray3<'_, f64>, what: &str) -> PyResult<Vec<Matrix3<f64>>> {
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

fn to_rows(p: &[Vector3<f64>]) -> Array2<f64> {
    Array2::from_shape_fn((p.len(), 3), |(i, j)| p[i][j])
}

fn to_matrices(m: &[Matrix3<f64>]) -> Array3<f64> {
    Array3::from_shape_fn((m.len(), 3, 3), |(i, r, c)| m[i][(r, c)])
}

fn to_array(m: &Matrix3<f64>) -> Array2<f64> {
    Array2::from_shape_fn((3, 3), |(r, c)| m[(r, c)])
}

fn to_square(m: &DMatrix<f64>) -> Array2<f64> {
    Array2::from_shape_fn(m.shape(), |(r, c)| m[(r, c)])
}

fn parse<T: std::str::FromStr<Err = Error>>(py: Python<'_>, s: &str) -> PyResult<T> {
    s.parse().map_err(|e| core_error(py, e))
}

fn convention(py: Python<'_>, s: &str) -> PyResult<HelmertConvention> {
    match s {
        "position_vector" => Ok(HelmertConvention::PositionVector),
        "coordinate_frame" => Ok(HelmertConvention::CoordinateFrame),
        other => Err(core_error(
            py,
            Error::UnknownOption {
                option: "convention",
                value: other.to_string(),
                expected: "position_vector, coordinate_frame",
            },
        )),
    }
}

/// The result of a fit, held in Rust; numpy arrays are made when read, so a
/// caller pays only for what it uses.
#[pyclass(frozen, name = "TransformFit", module = "metronet._core")]
struct PyTransformFit {
    snooped: transform::Snooped,
    /// Whether data snooping was asked for, and with the a-priori (chi-square) test.
    snooping: bool,
    a_priori: bool,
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
            .map(|r| (r.index, r.statistic, r.critical, r.round))
            .collect()
    }
    /// Per kept point, the snooping statistic (chi-square or F; without
    /// snooping the chi-square form) and the critical value.
    #[getter]
    fn point_statistic(&self) -> Vec<Option<f64>> {
        self.snooped.statistic.clone()
    }
    /// The snooping test: "chi2(3)" (stated sigmas) or "F(3, dof-3)"; None without snooping.
    #[getter]
    fn test(&self) -> Option<&'static str> {
        self.snooping.then_some(if self.a_priori {
            "chi2(3)"
        } else {
            "F(3, dof-3)"
        })
    }
    #[getter]
    fn critical(&self) -> Option<f64> {
        self.snooped.critical.filter(|_| self.snooping)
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
        to_array(&self.snooped.fit.transform.matrix()).into_pyarray(py)
    }
    #[getter]
    fn translation<'py>(&self, py: Python<'py>) -> Vec3Py<'py> {
        Array1::from_iter(self.snooped.fit.transform.translation().iter().copied()).into_pyarray(py)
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
            .map(|r| to_array(&r).into_pyarray(py))
    }
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> RowsPy<'py> {
        to_square(&self.snooped.fit.transform.covariance).into_pyarray(py)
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
        to_rows(&self.snooped.fit.residual_source).into_pyarray(py)
    }
    #[getter]
    fn residual_target<'py>(&self, py: Python<'py>) -> RowsPy<'py> {
        to_rows(&self.snooped.fit.residual_target).into_pyarray(py)
    }
    #[getter]
    fn iterations(&self) -> usize {
        self.snooped.fit.iterations
    }
    #[getter]
    fn termination(&self) -> &'static str {
        self.snooped.fit.termination.as_str()
    }
    #[getter]
    fn converged(&self) -> bool {
        self.snooped.fit.termination.is_usable()
    }
}

/// Fit `target = S source + T`.
#[pyfunction]
#[pyo3(signature = (source, target, source_cov, target_cov, model, method, max_iterations, tolerance, snooping=None))]
#[allow(clippy::too_many_arguments)]
fn fit_transform<'py>(
    py: Python<'py>,
    source: PyReadonlyArray2<'py, f64>,
    target: PyReadonlyArray2<'py, f64>,
    source_cov: Option<PyReadonlyArray3<'py, f64>>,
    target_cov: Option<PyReadonlyArray3<'py, f64>>,
    model: &str,
    method: &str,
    max_iterations: usize,
    tolerance: f64,
    snooping: Option<(f64, usize, bool)>,
) -> PyResult<PyTransformFit> {
    let src = points(&source, "source")?;
    let tgt = points(&target, "target")?;
    let cs = source_cov.map(|c| matrices(&c, "source_cov")).transpose()?;
    let ct = target_cov.map(|c| matrices(&c, "target_cov")).transpose()?;
    let (model, method): (Model, Method) = (parse(py, model)?, parse(py, method)?);
    let options = Options {
        max_iterations,
        tolerance,
    };
    // Without snooping: one fit (no rejections), its points' chi-square statistics.
    let (significance, max_rejections, a_priori) = snooping.unwrap_or((0.001, 0, true));
    let rules = transform::PointSnooping {
        significance,
        max_rejections,
        a_priori,
    };
    let snooped = run(py, || {
        transform::fit_with_snooping(
            &src,
            &tgt,
            cs.as_deref(),
            ct.as_deref(),
            model,
            method,
            &options,
            &rules,
        )
    })?;
    Ok(PyTransformFit {
        snooped,
        snooping: snooping.is_some(),
        a_priori,
    })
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
    let model: Model = parse(py, model)?;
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
        base.with_covariance(cov)?.apply(&pts, pc.as_deref())
    })?;
    Ok((
        to_rows(&out).into_pyarray(py),
        to_matrices(&out_cov).into_pyarray(py),
    ))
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
    d.set_item("matrix", to_array(&f.matrix).into_pyarray(py))?;
    d.set_item(
        "translation",
        Array1::from_iter(f.translation.iter().copied()).into_pyarray(py),
    )?;
    d.set_item("sigma0", f.sigma0)?;
    d.set_item("cost", f.cost)?;
    d.set_item(
        "residual_source",
        to_rows(&f.residual_source).into_pyarray(py),
    )?;
    d.set_item(
        "residual_target",
        to_rows(&f.residual_target).into_pyarray(py),
    )?;
    d.set_item("iterations", f.iterations)?;
    d.set_item("converged", f.converged)?;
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
        convention: self::convention(py, convention)?,
        exact,
    };
    let s = h.forward();
    Ok((
        s.scale,
        to_array(&s.matrix).into_pyarray(py),
        Array1::from_iter(s.translation.iter().copied()).into_pyarray(py),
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
    let h = Helmert::inverse(&sim, self::convention(py, convention)?, exact);
    Ok((
        Array1::from_iter(h.translation.iter().copied()).into_pyarray(py),
        Array1::from_iter(h.rotation_rad.iter().copied()).into_pyarray(py),
        h.ds_ppm,
    ))
}

/// The names of every core error variant (for the mapping test).
#[pyfunction]
fn error_kinds() -> Vec<&'static str> {
    Error::KINDS.to_vec()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTransformFit>()?;
    m.add_function(wrap_pyfunction!(fit_transform, m)?)?;
    m.add_function(wrap_pyfunction!(apply_transform, m)?)?;
    m.add_function(wrap_pyfunction!(fit_affine_indirect, m)?)?;
    m.add_function(wrap_pyfunction!(helmert_forward, m)?)?;
    m.add_function(wrap_pyfunction!(helmert_inverse, m)?)?;
    m.add_function(wrap_pyfunction!(error_kinds, m)?)?;
    m.add_class::<network::PyNetworkAdjustment>()?;
    m.add_function(wrap_pyfunction!(network::adjust_network, m)?)?;
    m.add_function(wrap_pyfunction!(network::plan_network, m)?)?;
    m.add_function(wrap_pyfunction!(network::simulate_rocket_sled, m)?)?;
    target::register(m)?;
    m.add_function(wrap_pyfunction!(workbook::write_workbook, m)?)?;
    m.add("DEGENERACY_RATIO", transform::DEGENERACY_RATIO)?;
    Ok(())
}
