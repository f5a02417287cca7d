// Files through metronet-io: a JSON document read into columns; a results
// object (dicts, lists, numbers, text and metronet._core.Table) to JSON, and
// sheets of tables with their layout to a workbook. Conversion only; the
// layout is decided in python/metronet/io/excel.py.

use crate::table::PyTable;
use metronet_io::json;
use metronet_io::json_read::{self, Cell, Cells};
use metronet_io::step;
use metronet_io::xlsx::{self, Chart, ChartKind, Layout, Series, Sheet};
use numpy::IntoPyArray;
use pyo3::exceptions::{PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::collections::HashMap;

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

fn value(
    out: &mut String,
    v: &Bound<'_, PyAny>,
    indent: usize,
    spill: &mut dyn FnMut(&mut String),
) -> PyResult<()> {
    if v.is_none() {
        out.push_str("null");
    } else if let Ok(b) = v.cast::<PyBool>() {
        out.push_str(if b.is_true() { "true" } else { "false" });
    } else if v.is_instance_of::<PyInt>() {
        out.push_str(&v.str()?.to_cow()?);
    } else if let Ok(s) = v.cast::<PyString>() {
        json::string(out, &s.to_cow()?);
    } else if let Ok(t) = v.cast::<PyTable>() {
        json::table_spilling(out, &t.get().table, indent, spill);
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
            value(out, &item, indent + 1, spill)?;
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
                value(out, item, indent, spill)?;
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
            value(out, item, indent + 1, spill)?;
        }
        pad(out, indent);
        out.push(']');
    } else if v.hasattr("tolist")? {
        // A numpy array or scalar: its Python values.
        value(out, &v.call_method0("tolist")?, indent, spill)?;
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
    value(&mut out, results, 0, &mut |_| {})?;
    out.push('\n');
    Ok(out)
}

/// A results object written as JSON to the file `path`, as it is made (the
/// text is never one string, nor a Python one).
#[pyfunction]
pub fn write_json_file(path: String, results: &Bound<'_, PyAny>) -> PyResult<()> {
    use std::io::Write;
    let failed = |e: std::io::Error| PyOSError::new_err(format!("{path}: {e}"));
    let mut file = std::io::BufWriter::new(std::fs::File::create(&path).map_err(failed)?);
    let mut error = None;
    let mut out = String::new();
    value(&mut out, results, 0, &mut |text: &mut String| {
        if error.is_none() {
            error = file.write_all(text.as_bytes()).err();
        }
        text.clear();
    })?;
    out.push('\n');
    match error {
        Some(e) => Err(failed(e)),
        None => file
            .write_all(out.as_bytes())
            .and_then(|_| file.flush())
            .map_err(failed),
    }
}

/// A column's texts as Python strings, equal ones one object while that
/// pays (repeated references: station and point names), not for a column
/// of names that hardly repeat (ids).
struct Texts<'py, 'c> {
    seen: HashMap<&'c str, Bound<'py, PyString>>,
    looked_up: usize,
    caching: bool,
}

impl<'py, 'c> Texts<'py, 'c> {
    fn new() -> Self {
        Texts {
            seen: HashMap::new(),
            looked_up: 0,
            caching: true,
        }
    }

    fn get(&mut self, py: Python<'py>, s: &'c str) -> Bound<'py, PyString> {
        if !self.caching {
            return PyString::new(py, s);
        }
        self.looked_up += 1;
        if let Some(t) = self.seen.get(s) {
            return t.clone();
        }
        let t = PyString::new(py, s);
        self.seen.insert(s, t.clone());
        // Mostly new names after a few thousand: no more caching.
        if self.looked_up >= 4096 && 4 * self.seen.len() > 3 * self.looked_up {
            self.caching = false;
            self.seen.clear();
        }
        t
    }
}

/// One cell as a Python value: None, bool, float, str (equal texts of a
/// column one object), an empty list or dict for a list or an object.
fn cell<'py, 'c>(
    py: Python<'py>,
    c: &'c Cell<'_>,
    texts: &mut Texts<'py, 'c>,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(match c {
        Cell::Empty => py.None().into_bound(py),
        Cell::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Cell::Number(x) => PyFloat::new(py, *x).into_any(),
        Cell::Text(s) => texts.get(py, s).into_any(),
        Cell::Nested("a list") => PyList::empty(py).into_any(),
        Cell::Nested(_) => PyDict::new(py).into_any(),
    })
}

/// Whether a cell is empty or text without space around it: a column of
/// such cells needs no trimming (Python's str.strip() strips what Rust's
/// trim() does, and the four separators U+001C to U+001F).
fn clean_text(c: &Cell<'_>) -> bool {
    let space = |c: char| c.is_whitespace() || ('\u{1c}'..='\u{1f}').contains(&c);
    match c {
        Cell::Empty => true,
        Cell::Text(s) => !s.is_empty() && !s.starts_with(space) && !s.ends_with(space),
        _ => false,
    }
}

/// A JSON document's tables as columns: `{"tables": [(name, records,
/// [(column, values, clean)])], "settings": [(key, value)] or None, "problems":
/// [(table, record, key, message)]}`, a column of numbers as a float
/// array (NaN: empty), any other as a list; or `{"unreadable": (line,
/// column, message)}` for text that is not JSON. `clean`: every cell is
/// None or text with no space around it.
#[pyfunction]
pub fn read_json<'py>(py: Python<'py>, data: &[u8]) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let doc = match py.detach(|| json_read::read(data)) {
        Ok(doc) => doc,
        Err(e) => {
            out.set_item("unreadable", (e.line, e.column, e.message))?;
            return Ok(out);
        }
    };
    let tables = PyList::empty(py);
    for t in doc.tables {
        let columns = PyList::empty(py);
        for c in t.columns {
            let mut clean = false;
            let values = match c.cells {
                Cells::Numbers(v) => v.into_pyarray(py).into_any(),
                Cells::Mixed(v) => {
                    clean = v.iter().all(clean_text);
                    let mut texts = Texts::new();
                    let items = v
                        .iter()
                        .map(|x| cell(py, x, &mut texts))
                        .collect::<PyResult<Vec<_>>>()?;
                    PyList::new(py, items)?.into_any()
                }
            };
            columns.append((c.name, values, clean))?;
        }
        tables.append((t.name, t.records, columns))?;
    }
    out.set_item("tables", tables)?;
    let settings = match doc.settings {
        Some(pairs) => {
            let list = PyList::empty(py);
            for (k, v) in &pairs {
                list.append((k, cell(py, v, &mut Texts::new())?))?;
            }
            list.into_any()
        }
        None => py.None().into_bound(py),
    };
    out.set_item("settings", settings)?;
    let problems: Vec<_> = doc
        .problems
        .into_iter()
        .map(|p| (p.table, p.record, p.key, p.message))
        .collect();
    out.set_item("problems", problems)?;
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

/// A chart: "scatter" (lines, no markers), "markers" or "column", title, x and y axis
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
                    "markers" => ChartKind::Markers,
                    "column" => ChartKind::Column,
                    other => {
                        return Err(PyValueError::new_err(format!(
                            "chart kind '{other}': expected scatter, markers or column"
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

/// `x` as an ISO 10303-21 real, to the last bit (metronet_io::step::real).
#[pyfunction]
pub fn step_real(x: f64) -> PyResult<String> {
    if !x.is_finite() {
        return Err(PyValueError::new_err(format!(
            "a STEP real is finite, not {x}"
        )));
    }
    let mut out = String::new();
    step::real(&mut out, x);
    Ok(out)
}

/// A block of STEP text written once per copy (metronet_io::step::Block):
/// `pieces` around `slots`, each `("number", offset)`, `("real", column)`
/// or `("name", 0)`; copy k's numbers from `first + k * size`, its reals
/// row k of `reals`, its name `names[k]`.
#[pyfunction]
pub fn step_copies(
    py: Python<'_>,
    pieces: Vec<String>,
    slots: Vec<(String, u64)>,
    first: u64,
    size: u64,
    reals: numpy::PyReadonlyArray2<'_, f64>,
    names: Vec<String>,
) -> PyResult<String> {
    let slots = slots
        .iter()
        .map(|(kind, value)| match kind.as_str() {
            "number" => Ok(step::Slot::Number(*value)),
            "real" => Ok(step::Slot::Real(*value as usize)),
            "name" => Ok(step::Slot::Name),
            _ => Err(PyValueError::new_err(format!("unknown slot '{kind}'"))),
        })
        .collect::<PyResult<Vec<_>>>()?;
    let reals = reals.as_array();
    let columns = reals.ncols();
    let reals: Vec<f64> = reals.iter().copied().collect();
    let block = step::Block { pieces, slots };
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    py.detach(|| block.copies(first, size, &reals, columns, &names))
        .map_err(|e| PyValueError::new_err(format!("STEP copies: {}", e.0)))
}
