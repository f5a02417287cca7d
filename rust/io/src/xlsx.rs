//! Tables to an Excel workbook with rust_xlsxwriter in constant-memory mode:
//! each sheet a table (or a record as key and value columns) with a bold,
//! frozen, filtering header row, every column's number format and width as
//! the caller lays them out, cells beyond +-flag highlighted in the flagged
//! columns, pages one sheet wide, and charts on a sheet "Charts". No
//! decisions about layout here.

use metronet_core::table::{Table, Values};
use rust_xlsxwriter::{
    Chart as XlsxChart, ChartFormat, ChartLine, ChartMarker, ChartMarkerType, ChartSolidFill,
    ChartType, ConditionalFormatCell, ConditionalFormatCellRule, Format, Formula, Workbook,
    Worksheet, XlsxError,
};

/// How one sheet's columns look: a width per column of the table's
/// [`Table::header`] (or of key, value for a record), and a number format
/// per column (for a record, per field: its value cell's).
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
    /// Markers alone, no lines (values whose order means nothing).
    Markers,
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

/// Marker series' colours in order: x, y, z as red, green, blue.
const PALETTE: [&str; 3] = ["#D62728", "#2CA02C", "#1F77B4"];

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

/// A number (in `format`, else the column's), NaN and infinities as
/// Excel's errors #NUM! and #DIV/0!.
fn number(
    ws: &mut Worksheet,
    row: u32,
    col: u16,
    x: f64,
    format: Option<&Format>,
) -> Result<(), XlsxError> {
    if x.is_finite() {
        match format {
            Some(f) => ws.write_number_with_format(row, col, x, f)?,
            None => ws.write_number(row, col, x)?,
        };
    } else {
        let error = if x.is_nan() { "#NUM!" } else { "#DIV/0!" };
        ws.write_formula(row, col, Formula::new(error).set_result(error))?;
    }
    Ok(())
}

/// Row `row` of `values` from column `col` on, over `width` columns
/// ([`Values::width`], found once per sheet), its numbers in `format` if
/// given; returns the next column.
fn cells(
    ws: &mut Worksheet,
    at: u32,
    col: u16,
    values: &Values,
    row: usize,
    width: usize,
    format: Option<&Format>,
) -> Result<u16, XlsxError> {
    match values {
        Values::Number(v) => {
            // An empty number is an empty cell in a table (NaN marks "none").
            if !v[row].is_nan() {
                number(ws, at, col, v[row], format)?;
            }
            Ok(col + 1)
        }
        Values::Integer(v) => {
            number(ws, at, col, v[row] as f64, format)?;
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
                number(ws, at, col + k as u16, *x, format)?;
            }
            Ok(col + *width as u16)
        }
        Values::Lists(v) => {
            for (k, x) in v[row].iter().enumerate() {
                number(ws, at, col + k as u16, *x, format)?;
            }
            Ok(col + width as u16)
        }
    }
}

/// Lay out the worksheet `ws` for the sheet `s`: name, widths, column
/// formats, header, page set-up, and a record's rows; returns the header.
/// Every format the sheet uses is registered here (the workbook's format
/// table takes them one sheet at a time: rust_xlsxwriter's registration is
/// not safe to race).
fn head(ws: &mut Worksheet, s: &Sheet<'_>) -> Result<Vec<String>, Error> {
    let bold = Format::new().set_bold();
    ws.set_name(&s.name)?;
    let header: Vec<String> = if s.record {
        vec!["key".into(), "value".into()]
    } else {
        s.table.header()
    };
    // Widths and a table's column formats first: cells written afterwards
    // take them.
    for (j, width) in s.layout.widths.iter().enumerate() {
        ws.set_column_width(j as u16, *width)?;
    }
    let formats: Vec<Option<Format>> = s
        .layout
        .formats
        .iter()
        .map(|f| f.as_ref().map(|f| Format::new().set_num_format(f)))
        .collect();
    if !s.record {
        for (j, fmt) in formats.iter().enumerate() {
            if let Some(fmt) = fmt {
                ws.set_column_format(j as u16, fmt)?;
            }
        }
    }
    for (j, h) in header.iter().enumerate() {
        ws.write_string_with_format(0, j as u16, h, &bold)?;
    }
    ws.set_freeze_panes(1, 0)?;
    // Printed as read: landscape, one page wide, the header on every page.
    ws.set_landscape()
        .set_print_fit_to_pages(1, 0)
        .set_repeat_rows(0, 0)?;
    if s.record {
        for (i, c) in s.table.columns.iter().enumerate() {
            let at = i as u32 + 1;
            ws.write_string(at, 0, &c.name)
                .map_err(|e| located(&s.name, at, 0, e))?;
            let format = formats.get(i).and_then(Option::as_ref);
            cells(ws, at, 1, &c.values, 0, c.values.width(), format)
                .map_err(|e| located(&s.name, at, 1, e))?;
        }
    }
    Ok(header)
}

/// Fill the worksheet `ws` laid out by [`head`] with a table's rows (in
/// their columns' formats), its filter and its highlighted cells; returns
/// the number of rows.
fn body(ws: &mut Worksheet, s: &Sheet<'_>, header: &[String], flag: f64) -> Result<u32, Error> {
    if s.record {
        return Ok(s.table.columns.len() as u32);
    }
    let n = s.table.rows();
    let widths: Vec<usize> = s.table.columns.iter().map(|c| c.values.width()).collect();
    for row in 0..n {
        let at = row as u32 + 1;
        let mut col = 0u16;
        for (c, &width) in s.table.columns.iter().zip(&widths) {
            col = cells(ws, at, col, &c.values, row, width, None)
                .map_err(|e| located(&s.name, at, col, e))?;
        }
    }
    let rows = n as u32;
    // A table's header filters its rows.
    if !header.is_empty() {
        ws.autofilter(0, 0, rows.max(1), header.len() as u16 - 1)?;
    }
    let flagged = Format::new()
        .set_background_color("#FFC7CE")
        .set_font_color("#9C0006");
    let rule = ConditionalFormatCell::new()
        .set_rule(ConditionalFormatCellRule::NotBetween(-flag, flag))
        .set_format(&flagged);
    for j in &s.layout.flagged {
        ws.add_conditional_format(1, *j, rows.max(1), *j, &rule)?;
    }
    Ok(rows)
}

/// Write the workbook `path`: the sheets, then the charts (if any) on a
/// sheet "Charts".
pub fn write(path: &str, sheets: &[Sheet<'_>], charts: &[Chart], flag: f64) -> Result<(), Error> {
    let mut wb = Workbook::new();
    let mut headers = Vec::with_capacity(sheets.len());
    for s in sheets {
        headers.push(head(wb.add_worksheet_with_constant_memory()?, s)?);
    }
    // The tables' rows, each sheet on a thread of its own (a constant-memory
    // worksheet writes its own temporary file; their formats are known).
    let counts = metronet_core::parallel::each(
        wb.worksheets_mut()
            .iter_mut()
            .zip(sheets.iter().zip(&headers))
            .collect(),
        |(ws, (s, header))| body(ws, s, header, flag),
    )
    .into_iter()
    .collect::<Result<Vec<_>, Error>>()?;
    let written: Vec<(String, Vec<String>, u32)> = sheets
        .iter()
        .zip(headers)
        .zip(counts)
        .map(|((s, h), n)| (s.name.clone(), h, n))
        .collect();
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
        ws.set_landscape().set_print_fit_to_pages(1, 1);
        for (k, spec) in charts.iter().enumerate() {
            let scatter = spec.kind == ChartKind::Scatter;
            let mut chart = XlsxChart::new(match spec.kind {
                ChartKind::Scatter => ChartType::ScatterStraight,
                ChartKind::Markers => ChartType::Scatter,
                ChartKind::Column => ChartType::Column,
            });
            for (i, series) in spec.series.iter().enumerate() {
                let (x, y) = (range(&series.x)?, range(&series.y)?);
                let s = chart
                    .add_series()
                    .set_name(&series.label)
                    .set_categories((x.0.as_str(), x.1, x.2, x.3, x.4))
                    .set_values((y.0.as_str(), y.1, y.2, y.3, y.4));
                if spec.kind == ChartKind::Markers {
                    // Each series its own colour: spreadsheets that pick
                    // one for every marker series leave them apart.
                    let colour = PALETTE[i % PALETTE.len()];
                    s.set_marker(
                        ChartMarker::new()
                            .set_type(ChartMarkerType::Circle)
                            .set_size(3)
                            .set_format(
                                ChartFormat::new()
                                    .set_solid_fill(ChartSolidFill::new().set_color(colour))
                                    .set_border(ChartLine::new().set_color(colour)),
                            ),
                    );
                } else {
                    s.set_format(ChartFormat::new().set_line(ChartLine::new().set_width(1.0)));
                }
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
