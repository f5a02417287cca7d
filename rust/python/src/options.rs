// The core's declarations (settings, a network document's tables) for the
// Python layer's schema, templates and command line, and Python values as
// the core's setting values. Conversion only.

use crate::core_error;
use metronet_core::network::schema;
use metronet_core::options::{self, Range, Spec, Value};
use metronet_core::table::TableSpec;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};

/// A Python value as a setting's value: bool, int (beyond 64 bits: its
/// float), float or str; anything else is refused.
fn value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<Value> {
    if v.is_instance_of::<PyBool>() || v.get_type().name()?.to_cow()?.as_ref() == "bool_" {
        return Ok(Value::Bool(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() || v.hasattr("__index__")? && !v.is_instance_of::<PyFloat>() {
        return Ok(match v.extract::<i64>() {
            Ok(i) => Value::Int(i),
            Err(_) => Value::Number(v.extract::<f64>().unwrap_or(f64::INFINITY)),
        });
    }
    if v.is_instance_of::<PyString>() {
        return Ok(Value::Text(v.extract()?));
    }
    if let Ok(x) = v.extract::<f64>() {
        if v.hasattr("imag")? && v.getattr("imag")?.extract::<f64>().is_ok_and(|i| i != 0.0) {
            return Err(PyTypeError::new_err(format!(
                "setting '{key}': a complex number"
            )));
        }
        return Ok(Value::Number(x));
    }
    Err(PyTypeError::new_err(format!(
        "setting '{key}': expected text, a number or true/false, got {}",
        v.get_type().name()?
    )))
}

/// The (key, value) pairs as the core takes them.
pub fn given(pairs: &[(String, Bound<'_, PyAny>)]) -> PyResult<Vec<(String, Value)>> {
    pairs
        .iter()
        .map(|(k, v)| Ok((k.clone(), value(k, v)?)))
        .collect()
}

fn python<'py>(py: Python<'py>, v: &Option<Value>) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        None => py.None().into_bound(py),
        Some(Value::Bool(b)) => b.into_pyobject(py)?.to_owned().into_any(),
        Some(Value::Int(i)) => i.into_pyobject(py)?.into_any(),
        Some(Value::Number(x)) => x.into_pyobject(py)?.into_any(),
        Some(Value::Text(t)) => t.into_pyobject(py)?.into_any(),
    })
}

fn range<'py>(py: Python<'py>, r: &Range) -> PyResult<Bound<'py, PyDict>> {
    let (low, high, low_open, high_open) = r.bounds();
    let d = PyDict::new(py);
    d.set_item("low", low)?;
    d.set_item("high", high)?;
    d.set_item("low_open", low_open)?;
    d.set_item("high_open", high_open)?;
    Ok(d)
}

fn specs_of(kind: &str) -> PyResult<Vec<Spec>> {
    match kind {
        "network" => Ok(metronet_core::network::settings::specs()),
        "transform" => Ok(metronet_core::transform::specs()),
        "pose" => Ok(metronet_core::target::settings::specs()),
        other => Err(PyValueError::new_err(format!(
            "document kind '{other}': expected network, transform or pose"
        ))),
    }
}

/// Every setting of a document kind: key, kind, default, choices, range, help.
#[pyfunction]
pub fn settings_specs<'py>(py: Python<'py>, kind: &str) -> PyResult<Vec<Bound<'py, PyDict>>> {
    specs_of(kind)?
        .iter()
        .map(|s| {
            let d = PyDict::new(py);
            d.set_item("key", s.key)?;
            d.set_item("kind", s.kind.as_str())?;
            d.set_item("default", python(py, &s.default)?)?;
            d.set_item("choices", s.kind.choices())?;
            d.set_item("range", range(py, &s.range)?)?;
            d.set_item("help", s.help)?;
            Ok(d)
        })
        .collect()
}

fn table_spec<'py>(py: Python<'py>, t: &TableSpec) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", t.name)?;
    d.set_item("required", t.required)?;
    d.set_item("key", t.key)?;
    d.set_item("help", t.help)?;
    let columns = t
        .columns
        .iter()
        .map(|c| {
            let e = PyDict::new(py);
            e.set_item("name", c.name)?;
            e.set_item("kind", c.kind.as_str())?;
            e.set_item("required", c.required)?;
            e.set_item("choices", c.kind.choices())?;
            e.set_item("range", range(py, &c.range)?)?;
            e.set_item("help", c.help)?;
            Ok(e)
        })
        .collect::<PyResult<Vec<_>>>()?;
    d.set_item("columns", columns)?;
    Ok(d)
}

/// The tables of a network document, as the core reads them.
#[pyfunction]
pub fn network_tables(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    schema::tables().iter().map(|t| table_spec(py, t)).collect()
}

/// The settings `given` of a document kind checked against their specs,
/// with every default: a dict of every key.
#[pyfunction]
pub fn check_settings<'py>(
    py: Python<'py>,
    kind: &str,
    given: Vec<(String, Bound<'py, PyAny>)>,
) -> PyResult<Bound<'py, PyDict>> {
    let specs = specs_of(kind)?;
    let values = self::given(&given)?;
    let mut s = options::parse(&specs, &values);
    s.check().map_err(|e| core_error(py, e))?;
    let d = PyDict::new(py);
    for spec in &specs {
        let v = match spec.kind {
            options::Kind::Bool => Some(Value::Bool(s.bool(spec.key))),
            options::Kind::Int => Some(Value::Int(s.int(spec.key))),
            options::Kind::Number => s.number(spec.key).map(Value::Number),
            options::Kind::Text | options::Kind::Choice(_) => {
                s.text(spec.key).map(|t| Value::Text(t.into()))
            }
        };
        d.set_item(spec.key, python(py, &v)?)?;
    }
    Ok(d)
}
