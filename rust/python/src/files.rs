// Result files through metronet-io: a results object (dicts, lists, numbers,
// text and metronet._core.Table) to JSON text, and sheets of tables with
// their layout to a workbook. Conversion only; the layout is decided in
// python/metronet/io/excel.py.

use crate::table::PyTable;
use metronet_io::json;
use metronet_io::xlsx::{self, Chart, ChartKind, Layout, Series, Sheet};
use pyo3::exceptions::{PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

fn pad(out: &mut String, indent: usize) {
    out.push('\n');
    out.extend(std::iter::repeat_n(' ', indent));
}

/// Whether `v` is written on one line (a number, text, a list of those).
fn scalar(v: &Bound<'_, PyAny>) -> bool {
    v.is_none()
        || v.is_instance_of::<PyBool>()
        || v.is_instance_of::<PyInt>()
        || v.is_instance_of::<PyFloat>()
        || v.is_instance_of::<PyString>()
}

fn value(out: &mut String, v: &Bound<'_, PyAny>, indent: usize) -> PyResult<()> {
    if v.is_none() {
        out.push_str("null");
    } else if let Ok(b) = v.cast::<PyBool>() {
        out.push_str(if b.is_true() { "true" } else { "false" });
    } else if v.is_instance_of::<PyInt>() {
        out.push_str(&v.str()?.to_cow()?);
    } else if let Ok(s) = v.cast::<PyString>() {
        json::string(out, &s.to_cow()?);
    } else if let Ok(t) = v.cast::<PyTable>() {
        json::table(out, &t.get().table, indent);
    } else if let Ok(d) = v.cast::<PyDict>() {
        if d.is_empty() {
            out.push_str("{}");
            return Ok(());
        }
        out.push('{');
        for (k, (key, item)) in d.iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            pad(out, indent + 1);
            let key = key
                .cast::<PyString>()
                .map_err(|_| PyTypeError::new_err("a JSON object's keys are text"))?;
            json::string(out, &key.to_cow()?);
            out.push_str(": ");
            value(out, &item, indent + 1)?;
        }
        pad(out, indent);
        out.push('}');
    } else if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = v.try_iter()?.collect::<PyResult<_>>()?;
        if items.iter().all(scalar) {
            out.push('[');
            for (k, item) in items.iter().enumerate() {
                if k > 0 {
                    out.push_str(", ");
                }
                value(out, item, indent)?;
            }
            out.push(']');
            return Ok(());
        }
        out.push('[');
        for (k, item) in items.iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            pad(out, indent + 1);
            value(out, item, indent + 1)?;
        }
        pad(out, indent);
        out.push(']');
    } else if v.hasattr("tolist")? {
        // A numpy array or scalar: its Python values.
        value(out, &v.call_method0("tolist")?, indent)?;
    } else if let Ok(x) = v.extract::<f64>() {
        json::number(out, x);
    } else {
        return Err(PyTypeError::new_err(format!(
            "cannot write {} as JSON",
            v.get_type().name()?
        )));
    }
    Ok(())
}

/// A results object as JSON text (NaN and infinities as null), tables as
/// lists of row objects, one a line.
#[pyfunction]
pub fn write_json(results: &Bound<'_, PyAny>) -> PyResult<String> {
    let mut out = String::new();
    value(&mut out, results, 0)?;
    out.push('\n');
    Ok(out)
}

/// A sheet: name, table, whether it is a record (key and value columns),
/// each column's number format (or None) and width, and the columns whose
/// cells beyond +-flag are highlighted.
type SheetSpec<'py> = (
    String,
    PyRef<'py, PyTable>,
    bool,
    Vec<Option<String>>,
    Vec<f64>,
    Vec<u16>,
);

/// A chart: "scatter" (lines, no markers) or "column", title, x and y axis
/// titles, and its series (name, (sheet, x column), (sheet, y column)).
type ChartSpec = (
    String,
    String,
    String,
    String,
    Vec<(String, (String, String), (String, String))>,
);

/// Writes the workbook `path`.
#[pyfunction]
pub fn write_workbook(
    py: Python<'_>,
    path: String,
    sheets: Vec<SheetSpec<'_>>,
    charts: Vec<ChartSpec>,
    flag: f64,
) -> PyResult<()> {
    let tables: Vec<_> = sheets.iter().map(|s| s.1.table.clone()).collect();
    let sheets: Vec<Sheet<'_>> = sheets
        .iter()
        .zip(&tables)
        .map(
            |((name, _, record, formats, widths, flagged), table)| Sheet {
                name: name.clone(),
                table,
                record: *record,
                layout: Layout {
                    formats: formats.clone(),
                    widths: widths.clone(),
                    flagged: flagged.clone(),
                },
            },
        )
        .collect();
    let charts = charts
        .into_iter()
        .map(|(kind, title, x_title, y_title, series)| {
            Ok(Chart {
                kind: match kind.as_str() {
                    "scatter" => ChartKind::Scatter,
                    "column" => ChartKind::Column,
                    other => {
                        return Err(PyValueError::new_err(format!(
                            "chart kind '{other}': expected scatter or column"
                        )))
                    }
                },
                title,
                x_title,
                y_title,
                series: series
                    .into_iter()
                    .map(|(label, x, y)| Series { label, x, y })
                    .collect(),
            })
        })
        .collect::<PyResult<Vec<_>>>()?;
    // A panic in the writer (a full disk in its temporary files) is an
    // error of the machine, not a crash.
    let written = py.detach(|| {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            xlsx::write(&path, &sheets, &charts, flag)
        }))
    });
    match written {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(PyOSError::new_err(format!("{path}: {}", e.message))),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "the writer stopped".into());
            Err(PyOSError::new_err(format!("{path}: {msg}")))
        }
    }
}
