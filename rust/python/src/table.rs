// Tables between Python and the core: `metronet._core.Table` holds a core
// table (named columns with units); Python columns (numpy arrays, lists of
// text, flags or numbers) become its columns and back. Conversion only.

use metronet_core::table::{Column, Shape, Table, Values};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyKeyError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString};
use std::sync::Arc;

#[pyclass(frozen, name = "Table", module = "metronet._core")]
pub struct PyTable {
    pub table: Arc<Table>,
}

fn shape_of(s: &str) -> PyResult<Shape> {
    match s {
        "rows" => Ok(Shape::Rows),
        "record" => Ok(Shape::Record),
        "list" => Ok(Shape::List),
        other => Err(PyValueError::new_err(format!(
            "table shape '{other}': expected rows, record or list"
        ))),
    }
}

fn shape_name(s: Shape) -> &'static str {
    match s {
        Shape::Rows => "rows",
        Shape::Record => "record",
        Shape::List => "list",
    }
}

fn wrong(name: &str, what: &str) -> PyErr {
    PyTypeError::new_err(format!("table column '{name}': {what}"))
}

/// A Python column as core values: a float numpy array (1-D numbers, 2-D
/// rows of numbers), an integer numpy array, or a sequence of text, flags,
/// numbers or lists of numbers (None: empty); a sequence of whole
/// numbers alone is a column of integers.
fn values(name: &str, v: &Bound<'_, PyAny>) -> PyResult<Values> {
    if let Ok(a) = v.cast::<numpy::PyArrayDyn<f64>>() {
        let a = a.readonly();
        let view = a.as_array();
        return match view.ndim() {
            1 => Ok(Values::Number(view.iter().copied().collect())),
            2 => Ok(Values::Vectors {
                width: view.shape()[1],
                values: view.iter().copied().collect(),
            }),
            d => Err(wrong(name, &format!("a {d}-D array; expected 1-D or 2-D"))),
        };
    }
    if let Ok(a) = v.cast::<numpy::PyArrayDyn<i64>>() {
        if a.ndim() == 1 {
            return Ok(Values::Integer(
                a.readonly().as_array().iter().copied().collect(),
            ));
        }
        return Err(wrong(name, "an integer array that is not 1-D"));
    }
    let items: Vec<Bound<'_, PyAny>> = v.try_iter()?.collect::<PyResult<_>>()?;
    let first = items.iter().find(|x| !x.is_none());
    let Some(first) = first else {
        return Ok(Values::Number(vec![f64::NAN; items.len()]));
    };
    if first.is_instance_of::<PyString>() {
        let text = items
            .iter()
            .map(|x| {
                if x.is_none() {
                    Ok(None)
                } else {
                    x.extract::<String>()
                        .map(Some)
                        .map_err(|_| wrong(name, "text mixed with other values"))
                }
            })
            .collect::<PyResult<_>>()?;
        return Ok(Values::Text(text));
    }
    if first.is_instance_of::<PyBool>() {
        let flags = items
            .iter()
            .map(|x| {
                if x.is_none() {
                    Ok(None)
                } else if x.is_instance_of::<PyBool>() {
                    Ok(Some(x.extract::<bool>()?))
                } else {
                    Err(wrong(name, "true/false mixed with other values"))
                }
            })
            .collect::<PyResult<_>>()?;
        return Ok(Values::Bool(flags));
    }
    // Whole numbers stay whole (a count is not written as 5.0), when every
    // item is one.
    if items
        .iter()
        .all(|x| x.is_instance_of::<PyInt>() && !x.is_instance_of::<PyBool>())
    {
        if let Ok(whole) = items.iter().map(|x| x.extract::<i64>()).collect() {
            return Ok(Values::Integer(whole));
        }
    }
    if first.is_instance_of::<PyFloat>()
        || first.is_instance_of::<PyInt>()
        || first.extract::<f64>().is_ok()
    {
        let numbers = items
            .iter()
            .map(|x| {
                if x.is_none() {
                    Ok(f64::NAN)
                } else if x.is_instance_of::<PyBool>() || x.is_instance_of::<PyString>() {
                    Err(wrong(name, "numbers mixed with other values"))
                } else {
                    x.extract::<f64>()
                        .map_err(|_| wrong(name, "numbers mixed with other values"))
                }
            })
            .collect::<PyResult<_>>()?;
        return Ok(Values::Number(numbers));
    }
    let lists: Vec<Vec<f64>> = items
        .iter()
        .map(|x| x.extract::<Vec<f64>>())
        .collect::<PyResult<_>>()
        .map_err(|_| {
            wrong(
                name,
                "expected numbers, text, true/false or lists of numbers",
            )
        })?;
    let width = lists.first().map_or(0, |l| l.len());
    if width > 0 && lists.iter().all(|l| l.len() == width) {
        Ok(Values::Vectors {
            width,
            values: lists.concat(),
        })
    } else {
        Ok(Values::Lists(lists))
    }
}

/// A core column as Python: numbers and rows of numbers as numpy arrays,
/// text and flags as lists (None: empty), lists as lists.
pub fn column_to_python<'py>(py: Python<'py>, v: &Values) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Values::Number(x) => PyArray1::from_slice(py, x).into_any(),
        Values::Integer(x) => PyArray1::from_slice(py, x).into_any(),
        Values::Text(x) => PyList::new(py, x)?.into_any(),
        Values::Bool(x) => PyList::new(py, x)?.into_any(),
        Values::Vectors { width, values } => {
            Array2::from_shape_vec((values.len() / (*width).max(1), *width), values.clone())
                .map_err(|e| PyValueError::new_err(e.to_string()))?
                .into_pyarray(py)
                .into_any()
        }
        Values::Lists(x) => PyList::new(py, x)?.into_any(),
    })
}

/// One cell as a Python value (NaN as None).
fn cell<'py>(py: Python<'py>, v: &Values, row: usize) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Values::Number(x) => {
            if x[row].is_nan() {
                py.None().into_bound(py)
            } else {
                x[row].into_pyobject(py)?.into_any()
            }
        }
        Values::Integer(x) => x[row].into_pyobject(py)?.into_any(),
        Values::Text(x) => x[row].clone().into_pyobject(py)?.into_any(),
        Values::Bool(x) => x[row].into_pyobject(py)?.to_owned().into_any(),
        Values::Vectors { width, values } => {
            PyList::new(py, &values[row * width..(row + 1) * width])?.into_any()
        }
        Values::Lists(x) => PyList::new(py, &x[row])?.into_any(),
    })
}

impl PyTable {
    pub fn of(table: Table) -> PyTable {
        PyTable {
            table: Arc::new(table),
        }
    }

    fn row<'py>(&self, py: Python<'py>, row: usize) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for c in &self.table.columns {
            d.set_item(&c.name, cell(py, &c.values, row)?)?;
        }
        Ok(d)
    }
}

#[pymethods]
impl PyTable {
    /// A table from columns: `columns` maps each name (in order) to its
    /// values; `units` names the unit of any of them; `shape` is how JSON
    /// writes it (rows, record or list).
    #[new]
    #[pyo3(signature = (name, columns, units=None, shape="rows"))]
    fn new(
        name: String,
        columns: &Bound<'_, PyDict>,
        units: Option<&Bound<'_, PyDict>>,
        shape: &str,
    ) -> PyResult<Self> {
        let mut t = Table::new(&name, shape_of(shape)?);
        for (k, v) in columns.iter() {
            let cname: String = k.extract()?;
            let unit: Option<String> = match units {
                Some(u) => u.get_item(&cname)?.map(|x| x.extract()).transpose()?,
                None => None,
            };
            let values = values(&cname, &v)?;
            if !t.columns.is_empty() && values.len() != t.rows() {
                return Err(PyValueError::new_err(format!(
                    "table '{name}': column '{cname}' has {} rows, the others {}",
                    values.len(),
                    t.rows()
                )));
            }
            t.columns.push(Column {
                name: cname,
                unit: unit_of(unit.as_deref())?,
                values,
            });
        }
        Ok(PyTable::of(t))
    }

    #[getter]
    fn name(&self) -> &str {
        &self.table.name
    }
    #[getter]
    fn shape(&self) -> &'static str {
        shape_name(self.table.shape)
    }
    /// The column names, in order.
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.table.columns.iter().map(|c| c.name.clone()).collect()
    }
    /// Each column's unit ("" for a pure number).
    #[getter]
    fn units(&self) -> Vec<&'static str> {
        self.table.columns.iter().map(|c| c.unit).collect()
    }
    /// The names as a spreadsheet shows them (a column of k numbers a row
    /// as name_1 .. name_k), and their units.
    #[getter]
    fn header(&self) -> Vec<String> {
        self.table.header()
    }
    #[getter]
    fn header_units(&self) -> Vec<&'static str> {
        self.table.header_units()
    }
    fn __len__(&self) -> usize {
        self.table.rows()
    }
    fn __contains__(&self, name: &str) -> bool {
        self.table.column(name).is_some()
    }
    fn column<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        let c = self.table.column(name).ok_or_else(|| {
            PyKeyError::new_err(format!(
                "table '{}' has no column '{name}'",
                self.table.name
            ))
        })?;
        column_to_python(py, &c.values)
    }
    /// Pickling (a study sends a network's tables to its workers): the
    /// constructor and its arguments, each column as `column` gives it.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let py = slf.py();
        let me = slf.get();
        let columns = PyDict::new(py);
        let units = PyDict::new(py);
        for c in &me.table.columns {
            columns.set_item(&c.name, column_to_python(py, &c.values)?)?;
            if !c.unit.is_empty() {
                units.set_item(&c.name, c.unit)?;
            }
        }
        let args = (
            me.table.name.clone(),
            columns,
            units,
            shape_name(me.table.shape),
        );
        Ok((
            slf.get_type().into_any(),
            args.into_pyobject(py)?.into_any(),
        ))
    }
    /// Every row as a dict (numbers NaN as None).
    fn rows<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        (0..self.table.rows()).map(|r| self.row(py, r)).collect()
    }
    /// Row `index` as a dict (numbers NaN as None), without converting
    /// the table's columns.
    fn at<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyDict>> {
        if index >= self.table.rows() {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "table '{}' has {} rows, not row {index}",
                self.table.name,
                self.table.rows()
            )));
        }
        self.row(py, index)
    }
    /// The first row as a dict (a record's fields).
    fn record<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        if self.table.rows() == 0 {
            return Ok(PyDict::new(py));
        }
        self.row(py, 0)
    }
    /// A list table's values.
    fn values<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match self.table.columns.first() {
            Some(c) => match &c.values {
                Values::Number(_) | Values::Integer(_) | Values::Vectors { .. } => {
                    column_to_python(py, &c.values)?.call_method0("tolist")
                }
                other => column_to_python(py, other),
            },
            None => Ok(PyList::empty(py).into_any()),
        }
    }
    fn __repr__(&self) -> String {
        format!(
            "Table({:?}, {} rows, columns {:?})",
            self.table.name,
            self.table.rows(),
            self.columns()
        )
    }
}

/// The units a table's columns may carry.
const UNITS: [&str; 9] = ["", "mm", "mm2", "deg", "arcsec", "ppm", "px", "rad", "m"];

fn unit_of(u: Option<&str>) -> PyResult<&'static str> {
    let u = u.unwrap_or("");
    UNITS
        .iter()
        .find(|x| **x == u)
        .copied()
        .ok_or_else(|| PyValueError::new_err(format!("unit '{u}': expected one of {UNITS:?}")))
}
