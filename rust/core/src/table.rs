//! Tables of named columns with their units: what an estimator's results
//! are handed out as (and what a document's tables are read from), so that
//! the writers of results files take columns as they are, and no layer
//! re-keys rows by name.

/// One column's values. Numbers are NaN where a row has none; text and
/// flags `None`.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    Number(Vec<f64>),
    Integer(Vec<i64>),
    Text(Vec<Option<String>>),
    Bool(Vec<Option<bool>>),
    /// `width` numbers a row (a rotation's nine, an ellipsoid's three),
    /// row after row.
    Vectors {
        width: usize,
        values: Vec<f64>,
    },
    /// A list of numbers a row, of any length (a solver's cost history).
    Lists(Vec<Vec<f64>>),
}

impl Values {
    pub fn len(&self) -> usize {
        match self {
            Values::Number(v) => v.len(),
            Values::Integer(v) => v.len(),
            Values::Text(v) => v.len(),
            Values::Bool(v) => v.len(),
            Values::Vectors { width, values } => values.len() / (*width).max(1),
            Values::Lists(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// How many spreadsheet columns the values take: a vector's width, the
    /// longest list (at least one), one otherwise.
    pub fn width(&self) -> usize {
        match self {
            Values::Vectors { width, .. } => *width,
            Values::Lists(v) => v.iter().map(Vec::len).max().unwrap_or(0).max(1),
            _ => 1,
        }
    }
}

/// A named column; `unit` is the unit of its numbers ("mm", "arcsec",
/// "deg", "ppm", "px", "" for a pure number), also the suffix of its name.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    pub name: String,
    pub unit: &'static str,
    pub values: Values,
}

/// How a table is written to JSON: a list of row objects, one object (a
/// table of one row, such as a summary), or the list of its one column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    Rows,
    Record,
    List,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub name: String,
    pub shape: Shape,
    pub columns: Vec<Column>,
}

impl Table {
    pub fn new(name: &str, shape: Shape) -> Table {
        Table {
            name: name.into(),
            shape,
            columns: Vec::new(),
        }
    }

    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.values.len())
    }

    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.name == name)
    }

    fn push(&mut self, name: &str, unit: &'static str, values: Values) -> &mut Self {
        debug_assert!(
            self.columns.is_empty() || values.len() == self.rows(),
            "column {name} of table {} has {} rows, not {}",
            self.name,
            values.len(),
            self.rows()
        );
        self.columns.push(Column {
            name: name.into(),
            unit,
            values,
        });
        self
    }

    /// A column of numbers in `unit` (NaN: none).
    pub fn number(&mut self, name: &str, unit: &'static str, v: Vec<f64>) -> &mut Self {
        self.push(name, unit, Values::Number(v))
    }

    pub fn integer(&mut self, name: &str, v: Vec<i64>) -> &mut Self {
        self.push(name, "", Values::Integer(v))
    }

    pub fn text(&mut self, name: &str, v: Vec<Option<String>>) -> &mut Self {
        self.push(name, "", Values::Text(v))
    }

    pub fn bool(&mut self, name: &str, v: Vec<Option<bool>>) -> &mut Self {
        self.push(name, "", Values::Bool(v))
    }

    pub fn vectors(
        &mut self,
        name: &str,
        unit: &'static str,
        width: usize,
        v: Vec<f64>,
    ) -> &mut Self {
        self.push(name, unit, Values::Vectors { width, values: v })
    }

    /// A list of numbers in `unit` a row, of any length.
    pub fn lists(&mut self, name: &str, unit: &'static str, v: Vec<Vec<f64>>) -> &mut Self {
        self.push(name, unit, Values::Lists(v))
    }
}

/// A record: a table of one row, built field by field.
#[derive(Clone, Debug)]
pub struct Record(Table);

impl Record {
    pub fn new(name: &str) -> Record {
        Record(Table::new(name, Shape::Record))
    }

    pub fn number(&mut self, name: &str, unit: &'static str, v: f64) -> &mut Self {
        self.0.number(name, unit, vec![v]);
        self
    }

    /// A number that may be absent (written as null).
    pub fn maybe(&mut self, name: &str, unit: &'static str, v: Option<f64>) -> &mut Self {
        self.number(name, unit, v.unwrap_or(f64::NAN))
    }

    pub fn integer(&mut self, name: &str, v: i64) -> &mut Self {
        self.0.integer(name, vec![v]);
        self
    }

    pub fn text(&mut self, name: &str, v: &str) -> &mut Self {
        self.0.text(name, vec![Some(v.to_string())]);
        self
    }

    pub fn bool(&mut self, name: &str, v: bool) -> &mut Self {
        self.0.bool(name, vec![Some(v)]);
        self
    }

    /// A fixed number of values (a matrix's nine).
    pub fn vector(&mut self, name: &str, unit: &'static str, v: Vec<f64>) -> &mut Self {
        let width = v.len();
        self.0.vectors(name, unit, width, v);
        self
    }

    /// A list of any length (a history).
    pub fn list(&mut self, name: &str, unit: &'static str, v: Vec<f64>) -> &mut Self {
        self.0.lists(name, unit, vec![v]);
        self
    }

    pub fn table(self) -> Table {
        self.0
    }
}

/// A column of a document's table as the core reads it: its name (with the
/// unit as suffix), kind, whether every row must have it, the range of its
/// numbers and what it means. The Python layer's schema, templates and
/// cell conversion take these declarations.
#[derive(Clone, Debug)]
pub struct ColumnSpec {
    pub name: &'static str,
    pub kind: crate::options::Kind,
    pub required: bool,
    pub range: crate::options::Range,
    pub help: &'static str,
}

/// A table of a document: its name, whether a document must have it, its
/// key column (unique values) if any, its columns and what it holds.
#[derive(Clone, Debug)]
pub struct TableSpec {
    pub name: &'static str,
    pub required: bool,
    pub key: Option<&'static str>,
    pub columns: Vec<ColumnSpec>,
    pub help: &'static str,
}

/// The columns of a table read by name, with every problem located: a
/// column of the wrong kind, a required column missing or a cell empty.
pub struct Reader<'a> {
    pub table: &'a Table,
    pub problems: Vec<crate::InputProblem>,
}

impl<'a> Reader<'a> {
    pub fn new(table: &'a Table) -> Self {
        Reader {
            table,
            problems: Vec::new(),
        }
    }

    fn wrong_kind(&mut self, name: &str, expected: &str) {
        self.problems.push(crate::InputProblem::of(
            &self.table.name,
            Some(name),
            format!("expected a column of {expected}"),
        ));
    }

    fn missing(&mut self, name: &str) {
        if self.table.rows() == 0 {
            return;
        }
        self.problems.push(crate::InputProblem::of(
            &self.table.name,
            None,
            format!("missing required column '{name}'"),
        ));
    }

    /// `values` of column `name`, which every row must have: a missing
    /// column, or else every empty cell, reported.
    fn require<T>(&mut self, name: &str, values: Vec<Option<T>>) -> Vec<Option<T>> {
        if self.table.column(name).is_none() {
            self.missing(name);
            return values;
        }
        for (row, v) in values.iter().enumerate() {
            if v.is_none() {
                self.problems.push(crate::InputProblem::at(
                    &self.table.name,
                    row,
                    Some(name),
                    "empty; a value is required",
                ));
            }
        }
        values
    }

    /// A column of numbers (`None`: empty or absent); a non-finite number is empty.
    pub fn numbers(&mut self, name: &str) -> Vec<Option<f64>> {
        let n = self.table.rows();
        match self.table.column(name).map(|c| &c.values) {
            None => vec![None; n],
            Some(Values::Number(v)) => v.iter().map(|x| x.is_finite().then_some(*x)).collect(),
            Some(Values::Integer(v)) => v.iter().map(|x| Some(*x as f64)).collect(),
            Some(_) => {
                self.wrong_kind(name, "numbers");
                vec![None; n]
            }
        }
    }

    /// A column of numbers every row must have (NaN where a problem was reported).
    pub fn required_numbers(&mut self, name: &str) -> Vec<f64> {
        let v = self.numbers(name);
        let v = self.require(name, v);
        v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect()
    }

    /// A column of text, trimmed (`None`: empty or absent).
    pub fn texts(&mut self, name: &str) -> Vec<Option<&'a str>> {
        let n = self.table.rows();
        let table = self.table;
        match table.column(name).map(|c| &c.values) {
            None => vec![None; n],
            Some(v) if is_blank(v) => vec![None; n],
            Some(Values::Text(v)) => v
                .iter()
                .map(|t| t.as_deref().map(str::trim).filter(|t| !t.is_empty()))
                .collect(),
            Some(_) => {
                self.wrong_kind(name, "text");
                vec![None; n]
            }
        }
    }

    /// A column of text every row must have (empty where a problem was reported).
    pub fn required_texts(&mut self, name: &str) -> Vec<&'a str> {
        let v = self.texts(name);
        let v = self.require(name, v);
        v.into_iter().map(Option::unwrap_or_default).collect()
    }

    pub fn bools(&mut self, name: &str) -> Vec<Option<bool>> {
        let n = self.table.rows();
        match self.table.column(name).map(|c| &c.values) {
            None => vec![None; n],
            Some(v) if is_blank(v) => vec![None; n],
            Some(Values::Bool(v)) => v.clone(),
            Some(_) => {
                self.wrong_kind(name, "true or false");
                vec![None; n]
            }
        }
    }

    /// A column of choices of `T` (each cell one of its names, or empty).
    pub fn choices<T: crate::options::Choice>(&mut self, name: &str) -> Vec<Option<T>> {
        let texts = self.texts(name);
        texts
            .iter()
            .enumerate()
            .map(|(row, t)| {
                let t = t.as_deref()?;
                match T::parse(t) {
                    Ok(c) => Some(c),
                    Err(e) => {
                        self.problems.push(crate::InputProblem::at(
                            &self.table.name,
                            row,
                            Some(name),
                            e.to_string(),
                        ));
                        None
                    }
                }
            })
            .collect()
    }

    /// A choice column every row must have.
    pub fn required_choices<T: crate::options::Choice>(&mut self, name: &str) -> Vec<Option<T>> {
        let texts = self.texts(name);
        self.require(name, texts);
        self.choices(name)
    }
}

/// A column with nothing in it (all NaN numbers: how an empty column of any
/// kind arrives when nothing says its kind), which reads as empty whatever
/// kind is asked for.
fn is_blank(values: &Values) -> bool {
    matches!(values, Values::Number(v) if v.iter().all(|x| x.is_nan()))
}

impl Table {
    /// The column names as a spreadsheet shows them: a column of vectors,
    /// or of lists whose longest has `width` > 1 numbers, becomes `name_1`
    /// .. `name_width` ([`Values::width`]).
    pub fn header(&self) -> Vec<String> {
        self.columns
            .iter()
            .flat_map(|c| match (&c.values, c.values.width()) {
                (Values::Lists(_), 1) => vec![c.name.clone()],
                (Values::Vectors { .. } | Values::Lists(_), w) => {
                    (1..=w).map(|k| format!("{}_{k}", c.name)).collect()
                }
                _ => vec![c.name.clone()],
            })
            .collect()
    }

    /// The unit of every column of [`Table::header`].
    pub fn header_units(&self) -> Vec<&'static str> {
        self.columns
            .iter()
            .flat_map(|c| vec![c.unit; c.values.width()])
            .collect()
    }
}
