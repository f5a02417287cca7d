// metronet._core: conversion between Python (numpy) and the core, error
// mapping and releasing the GIL; the writers of result files are
// metronet-io's, called through `files.rs`. No mathematics here; may not be
// imported by the core.

use metronet_core::solve::SolveReport;
use metronet_core::Error;
use nalgebra::{Matrix3, Vector3};
use numpy::ndarray::{Array2, Array3};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::panic::{catch_unwind, AssertUnwindSafe};

mod files;
mod network;
mod options;
mod table;
mod target;
mod transform;

pub(crate) type Vec3Py<'py> = Bound<'py, numpy::PyArray1<f64>>;
pub(crate) type RowsPy<'py> = Bound<'py, numpy::PyArray2<f64>>;
pub(crate) type MatricesPy<'py> = Bound<'py, numpy::PyArray3<f64>>;

/// The fields of a core error, for the exception that carries them.
fn details<'py>(py: Python<'py>, e: &Error) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match e {
        Error::InvalidInput { problems } => {
            let list: Vec<(String, Option<usize>, Option<String>, String)> = problems
                .iter()
                .map(|p| (p.table.clone(), p.row, p.column.clone(), p.reason.clone()))
                .collect();
            d.set_item("problems", list)?;
        }
        Error::DatumDefect { free_motions } => d.set_item("free_motions", free_motions.clone())?,
        Error::SingularNormalMatrix { rank, n } => {
            d.set_item("rank", rank)?;
            d.set_item("n", n)?;
        }
        Error::TooFewPoints {
            model,
            needed,
            given,
        } => {
            d.set_item("model", model)?;
            d.set_item("needed", needed)?;
            d.set_item("given", given)?;
        }
        Error::ShapeMismatch {
            what,
            expected,
            got,
        } => {
            d.set_item("what", what)?;
            d.set_item("expected", expected)?;
            d.set_item("got", got)?;
        }
        Error::UnknownOption {
            option,
            value,
            expected,
        } => {
            d.set_item("option", option)?;
            d.set_item("value", value)?;
            d.set_item("expected", expected.clone())?;
        }
        Error::ConflictingOptions { options, reason } => {
            d.set_item("options", options.to_vec())?;
            d.set_item("reason", reason)?;
        }
    }
    Ok(d)
}

/// The `metronet.errors` exception for a core error kind (`from_core`).
fn exception(py: Python<'_>, kind: &str, message: String, details: Bound<'_, PyDict>) -> PyErr {
    let raised = (|| {
        let exc = py
            .import("metronet.errors")?
            .call_method1("from_core", (kind, message, details))?;
        Ok(PyErr::from_value(exc))
    })();
    raised.unwrap_or_else(|err: PyErr| err)
}

/// Raise the `metronet.errors` class that matches a core error.
pub(crate) fn core_error(py: Python<'_>, e: Error) -> PyErr {
    match details(py, &e) {
        Ok(d) => exception(py, e.kind(), e.to_string(), d),
        Err(err) => err,
    }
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
            Err(exception(
                py,
                "Internal",
                format!("internal error: {msg}"),
                PyDict::new(py),
            ))
        }
    }
}

/// A solve report as a dict: termination, iterations, usable, message,
/// brief, cost_history.
pub(crate) fn report<'py>(py: Python<'py>, r: &SolveReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("termination", r.termination.as_str())?;
    d.set_item("iterations", r.iterations)?;
    d.set_item("usable", r.is_usable())?;
    d.set_item("message", r.message())?;
    d.set_item("brief", r.brief())?;
    d.set_item("cost_history", r.cost_history.clone())?;
    Ok(d)
}

pub(crate) fn rows_to_numpy<'py>(py: Python<'py>, v: &[Vector3<f64>]) -> RowsPy<'py> {
    Array2::from_shape_fn((v.len(), 3), |(i, j)| v[i][j]).into_pyarray(py)
}

pub(crate) fn matrices_to_numpy<'py>(py: Python<'py>, m: &[Matrix3<f64>]) -> MatricesPy<'py> {
    Array3::from_shape_fn((m.len(), 3, 3), |(i, r, c)| m[i][(r, c)]).into_pyarray(py)
}

/// The names of every core error variant (for the mapping test).
#[pyfunction]
fn error_kinds() -> Vec<&'static str> {
    Error::KINDS.to_vec()
}

/// The Helmert conventions: (name, the rotation matrix they state).
#[pyfunction]
fn helmert_conventions() -> Vec<(&'static str, &'static str)> {
    use metronet_core::conventions::HelmertConvention;
    HelmertConvention::ALL
        .iter()
        .map(|c| (c.as_str(), c.rotation_order()))
        .collect()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<table::PyTable>()?;
    m.add_class::<network::PyNetwork>()?;
    m.add_class::<network::PyNetworkAdjustment>()?;
    m.add_class::<network::PyMonteCarloSampler>()?;
    for f in [
        wrap_pyfunction!(error_kinds, m)?,
        wrap_pyfunction!(helmert_conventions, m)?,
        wrap_pyfunction!(options::settings_specs, m)?,
        wrap_pyfunction!(options::network_tables, m)?,
        wrap_pyfunction!(options::check_settings, m)?,
        wrap_pyfunction!(network::simulate_rocket_sled, m)?,
        wrap_pyfunction!(network::monte_carlo_chunks, m)?,
        wrap_pyfunction!(files::write_json, m)?,
        wrap_pyfunction!(files::write_json_file, m)?,
        wrap_pyfunction!(files::read_json, m)?,
        wrap_pyfunction!(files::write_workbook, m)?,
        wrap_pyfunction!(files::step_real, m)?,
        wrap_pyfunction!(files::step_copies, m)?,
    ] {
        m.add_function(f)?;
    }
    // The version is the workspace's (Cargo.toml), as the wheel's metadata.
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("DEG", metronet_core::conventions::DEG)?;
    m.add("ARCSEC", metronet_core::conventions::ARCSEC)?;
    transform::register(m)?;
    target::register(m)?;
    Ok(())
}
