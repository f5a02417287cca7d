// The Excel adapter's writer: python/metronet/excel.py decides the layout
// (sheets, number formats, widths, flagged columns, charts); this carries it
// out with rust_xlsxwriter, cell by cell as the tables come. No mathematics.

use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyString};
use rust_xlsxwriter::{
    Chart, ChartFormat, ChartLine, ChartMarker, ChartType, ConditionalFormatCell,
    ConditionalFormatCellRule, Format, Formula, Workbook, Worksheet, XlsxError,
};

/// A sheet: name, header, rows (any iterable of sequences), each column's
/// number format (or None) and width, and the columns whose cells beyond
/// +-flag are highlighted.
type SheetSpec<'py> = (
    String,
    Vec<String>,
    Bound<'py, PyAny>,
    Vec<Option<String>>,
    Vec<f64>,
    Vec<u16>,
);

/// A cell range: sheet, first row, column, last row (0-based).
type Range = (String, u32, u16, u32);

/// A chart: "scatter" (lines, no markers) or "column", title, x and y axis
/// titles, and its series (name, categories, values).
type ChartSpec = (String, String, String, String, Vec<(String, Range, Range)>);

fn os_error(path: &str, e: impl std::fmt::Display) -> PyErr {
    PyOSError::new_err(format!("{path}: {e}"))
}

/// One cell: None stays empty, bool, text, numbers (NaN and infinities as
/// Excel's errors #NUM! and #DIV/0!), anything else as its str().
fn write_cell(
    ws: &mut Worksheet,
    row: u32,
    col: u16,
    v: &Bound<'_, PyAny>,
) -> PyResult<Result<(), XlsxError>> {
    let done = if v.is_none() {
        return Ok(Ok(()));
    } else if let Ok(b) = v.cast::<PyBool>() {
        ws.write_boolean(row, col, b.is_true())
    } else if let Ok(s) = v.cast::<PyString>() {
        ws.write_string(row, col, s.to_cow()?.as_ref())
    } else if let Ok(x) = v.extract::<f64>() {
        if x.is_finite() {
            ws.write_number(row, col, x)
        } else {
            let error = if x.is_nan() { "#NUM!" } else { "#DIV/0!" };
            ws.write_formula(row, col, Formula::new(error).set_result(error))
        }
    } else {
        ws.write_string(row, col, v.str()?.to_cow()?.as_ref())
    };
    Ok(done.map(|_| ()))
}

/// Writes the workbook `path`: each sheet with a bold, frozen header row, and
/// the charts (if any) on a sheet "Charts".
#[pyfunction]
pub fn write_workbook(
    py: Python<'_>,
    path: String,
    sheets: Vec<SheetSpec<'_>>,
    charts: Vec<ChartSpec>,
    flag: f64,
) -> PyResult<()> {
    let err = |e: XlsxError| os_error(&path, e);
    let mut wb = Workbook::new();
    let bold = Format::new().set_bold();
    let flagged = Format::new()
        .set_background_color("#FFC7CE")
        .set_font_color("#9C0006");
    for (name, header, rows, formats, widths, flag_columns) in &sheets {
        let ws = wb.add_worksheet_with_constant_memory().map_err(err)?;
        ws.set_name(name).map_err(err)?;
        // Column formats first: cells written afterwards take them.
        for (j, (fmt, width)) in formats.iter().zip(widths).enumerate() {
            let j = j as u16;
            ws.set_column_width(j, *width).map_err(err)?;
            if let Some(fmt) = fmt {
                ws.set_column_format(j, &Format::new().set_num_format(fmt))
                    .map_err(err)?;
            }
        }
        for (j, h) in header.iter().enumerate() {
            ws.write_string_with_format(0, j as u16, h, &bold)
                .map_err(err)?;
        }
        ws.set_freeze_panes(1, 0).map_err(err)?;
        let mut n = 0u32;
        for row in rows.try_iter()? {
            n += 1;
            for (j, v) in row?.try_iter()?.enumerate() {
                write_cell(ws, n, j as u16, &v?)?.map_err(|e| {
                    let at = format!("sheet {name}, row {}, column {}: {e}", n + 1, j + 1);
                    os_error(&path, at)
                })?;
            }
        }
        let rule = ConditionalFormatCell::new()
            .set_rule(ConditionalFormatCellRule::NotBetween(-flag, flag))
            .set_format(&flagged);
        for j in flag_columns {
            ws.add_conditional_format(1, *j, n.max(1), *j, &rule)
                .map_err(err)?;
        }
    }
    if !charts.is_empty() {
        let ws = wb.add_worksheet();
        ws.set_name("Charts").map_err(err)?;
        for (k, (kind, title, x_title, y_title, series)) in charts.iter().enumerate() {
            let scatter = kind == "scatter";
            let mut chart = Chart::new(if scatter {
                ChartType::ScatterStraight
            } else {
                ChartType::Column
            });
            for (label, (xs, x0, xc, x1), (ys, y0, yc, y1)) in series {
                let s = chart
                    .add_series()
                    .set_name(label)
                    .set_categories((xs.as_str(), *x0, *xc, *x1, *xc))
                    .set_values((ys.as_str(), *y0, *yc, *y1, *yc))
                    .set_format(ChartFormat::new().set_line(ChartLine::new().set_width(1.0)));
                if scatter {
                    s.set_marker(ChartMarker::new().set_none());
                }
            }
            chart.title().set_name(title);
            chart.x_axis().set_name(x_title);
            chart.y_axis().set_name(y_title);
            chart.set_width(900).set_height(380);
            ws.insert_chart(k as u32 * 20, 0, &chart).map_err(err)?;
        }
    }
    py.detach(|| wb.save(&path)).map_err(err)
}
