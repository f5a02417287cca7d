//! Tables to an Excel workbook with rust_xlsxwriter in constant-memory mode:
//! each sheet a table (or a record as key and value columns) with a bold,
//! frozen header row, every column's number format and width as the caller
//! lays them out, cells beyond +-flag highlighted in the flagged columns,
//! and charts on a sheet "Charts". No decisions about layout here.

use metronet_core::table::{Table, Values};
use rust_xlsxwriter::{
    Chart as XlsxChart, ChartFormat, ChartLine, ChartMarker, ChartType, ConditionalFormatCell,
    ConditionalFormatCellRule, Format, Formula, Workbook, Worksheet, XlsxError,
};

/// How one sheet's columns look, one entry per column of the table's
/// [`Table::header`] (or of key, value for a record).
#[derive(Clone, Debug, Default)]
pub struct Layout {
    pub formats: Vec<Option<String>>,
    pub widths: Vec<f64>,
    /// Columns (by position) whose cells beyond +-flag are highlighted.
    pub flagged: Vec<u16>,
}

pub struct Sheet<'a> {
    pub name: String,
    pub table: &'a Table,
    /// A record written as two columns, key and value (a summary).
    pub record: bool,
    pub layout: Layout,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChartKind {
    /// Lines through the points, no markers.
    Scatter,
    Column,
}

/// A series: its name, and the (sheet, column) of its x and its y values.
pub struct Series {
    pub label: String,
    pub x: (String, String),
    pub y: (String, String),
}

pub struct Chart {
    pub kind: ChartKind,
    pub title: String,
    pub x_title: String,
    pub y_title: String,
    pub series: Vec<Series>,
}

/// What went wrong, located where a cell is to blame.
#[derive(Debug)]
pub struct Error {
    pub message: String,
}

fn located(sheet: &str, row: u32, col: u16, e: XlsxError) -> Error {
    Error {
        message: format!("sheet {sheet}, row {}, column {}: {e}", row + 1, col + 1),
    }
}

impl From<XlsxError> for Error {
    fn from(e: XlsxError) -> Error {
        Error {
            message: e.to_string(),
        }
    }
}

/// A number, NaN and infinities as Excel's errors #NUM! and #DIV/0!.
fn number(ws: &mut Worksheet, row: u32, col: u16, x: f64) -> Result<(), XlsxError> {
    if x.is_finite() {
        ws.write_number(row, col, x)?;
    } else {
        let error = if x.is_nan() { "#NUM!" } else { "#DIV/0!" };
        ws.write_formula(row, col, Formula::new(error).set_result(error))?;
    }
    Ok(())
}

/// Row `row` of `values` from column `col` on, over `width` columns
/// ([`Values::width`], found once per sheet); returns the next column.
fn cells(
    ws: &mut Worksheet,
    at: u32,
    col: u16,
    values: &Values,
    row: usize,
    width: usize,
) -> Result<u16, XlsxError> {
    match values {
        Values::Number(v) => {
            // An empty number is an empty cell in a table (NaN marks "none").
            if !v[row].is_nan() {
                number(ws, at, col, v[row])?;
            }
            Ok(col + 1)
        }
        Values::Integer(v) => {
            ws.write_number(at, col, v[row] as f64)?;
            Ok(col + 1)
        }
        Values::Text(v) => {
            if let Some(s) = &v[row] {
                ws.write_string(at, col, s)?;
            }
            Ok(col + 1)
        }
        Values::Bool(v) => {
            if let Some(b) = v[row] {
                ws.write_boolean(at, col, b)?;
            }
            Ok(col + 1)
        }
        Values::Vectors { width, values } => {
            for (k, x) in values[row * width..(row + 1) * width].iter().enumerate() {
                number(ws, at, col + k as u16, *x)?;
            }
            Ok(col + *width as u16)
        }
        Values::Lists(v) => {
            for (k, x) in v[row].iter().enumerate() {
                number(ws, at, col + k as u16, *x)?;
            }
            Ok(col + width as u16)
        }
    }
}

fn sheet(wb: &mut Workbook, s: &Sheet<'_>, flag: f64) -> Result<(String, Vec<String>, u32), Error> {
    let bold = Format::new().set_bold();
    let flagged = Format::new()
        .set_background_color("#FFC7CE")
        .set_font_color("#9C0006");
    let ws = wb.add_worksheet_with_constant_memory()?;
    ws.set_name(&s.name)?;
    let header: Vec<String> = if s.record {
        vec!["key".into(), "value".into()]
    } else {
        s.table.header()
    };
    // Column formats first: cells written afterwards take them.
    for (j, (fmt, width)) in s.layout.formats.iter().zip(&s.layout.widths).enumerate() {
        let j = j as u16;
        ws.set_column_width(j, *width)?;
        if let Some(fmt) = fmt {
            ws.set_column_format(j, &Format::new().set_num_format(fmt))?;
        }
    }
    for (j, h) in header.iter().enumerate() {
        ws.write_string_with_format(0, j as u16, h, &bold)?;
    }
    ws.set_freeze_panes(1, 0)?;
    let rows = if s.record {
        for (i, c) in s.table.columns.iter().enumerate() {
            let at = i as u32 + 1;
            ws.write_string(at, 0, &c.name)
                .map_err(|e| located(&s.name, at, 0, e))?;
            cells(ws, at, 1, &c.values, 0, c.values.width())
                .map_err(|e| located(&s.name, at, 1, e))?;
        }
        s.table.columns.len() as u32
    } else {
        let n = s.table.rows();
        let widths: Vec<usize> = s.table.columns.iter().map(|c| c.values.width()).collect();
        for row in 0..n {
            let at = row as u32 + 1;
            let mut col = 0u16;
            for (c, &width) in s.table.columns.iter().zip(&widths) {
                col = cells(ws, at, col, &c.values, row, width)
                    .map_err(|e| located(&s.name, at, col, e))?;
            }
        }
        n as u32
    };
    let rule = ConditionalFormatCell::new()
        .set_rule(ConditionalFormatCellRule::NotBetween(-flag, flag))
        .set_format(&flagged);
    for j in &s.layout.flagged {
        ws.add_conditional_format(1, *j, rows.max(1), *j, &rule)?;
    }
    Ok((s.name.clone(), header, rows))
}

/// Write the workbook `path`: the sheets, then the charts (if any) on a
/// sheet "Charts".
pub fn write(path: &str, sheets: &[Sheet<'_>], charts: &[Chart], flag: f64) -> Result<(), Error> {
    let mut wb = Workbook::new();
    let mut written = Vec::with_capacity(sheets.len());
    for s in sheets {
        written.push(sheet(&mut wb, s, flag)?);
    }
    let range =
        |(sheet, column): &(String, String)| -> Result<(String, u32, u16, u32, u16), Error> {
            let (name, header, rows) =
                written
                    .iter()
                    .find(|(n, _, _)| n == sheet)
                    .ok_or_else(|| Error {
                        message: format!("chart: no sheet {sheet}"),
                    })?;
            let col = header
                .iter()
                .position(|h| h == column)
                .ok_or_else(|| Error {
                    message: format!("chart: no column {column} on sheet {sheet}"),
                })? as u16;
            Ok((name.clone(), 1, col, (*rows).max(1), col))
        };
    if !charts.is_empty() {
        let ws = wb.add_worksheet();
        ws.set_name("Charts")?;
        for (k, spec) in charts.iter().enumerate() {
            let scatter = spec.kind == ChartKind::Scatter;
            let mut chart = XlsxChart::new(if scatter {
                ChartType::ScatterStraight
            } else {
                ChartType::Column
            });
            for series in &spec.series {
                let (x, y) = (range(&series.x)?, range(&series.y)?);
                let s = chart
                    .add_series()
                    .set_name(&series.label)
                    .set_categories((x.0.as_str(), x.1, x.2, x.3, x.4))
                    .set_values((y.0.as_str(), y.1, y.2, y.3, y.4))
                    .set_format(ChartFormat::new().set_line(ChartLine::new().set_width(1.0)));
                if scatter {
                    s.set_marker(ChartMarker::new().set_none());
                }
            }
            chart.title().set_name(&spec.title);
            chart.x_axis().set_name(&spec.x_title);
            chart.y_axis().set_name(&spec.y_title);
            chart.set_width(900).set_height(380);
            ws.insert_chart(k as u32 * 20, 0, &chart)?;
        }
    }
    wb.save(path)?;
    Ok(())
}
