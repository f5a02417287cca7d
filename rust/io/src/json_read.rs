//! A JSON document read into columns: one object, one key per table holding
//! a list of row objects, and `settings` as an object (docs/datamodel.md).
//! Keys are read case-insensitively (trimmed, lower case) and a key given
//! twice in one object is a problem; a column of numbers (and nulls) stays
//! a column of numbers, so that a million rows never become a million
//! objects. What the cells mean is for the validation to say; this only
//! reads them, every problem of the file's shape located by table, record
//! (from 1) and key.

use serde::de::{DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use std::borrow::Cow;
use std::collections::HashMap;
use std::fmt;

/// One cell as the file gives it.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell<'a> {
    /// The record does not give the key, or gives null.
    Empty,
    Bool(bool),
    Number(f64),
    /// Text, borrowed from the file where it has no escapes.
    Text(Cow<'a, str>),
    /// A list or an object where a value belongs ("a list", "an object").
    Nested(&'static str),
}

/// A column's cells: numbers while every cell is a number or empty (NaN
/// for empty), else each cell as it is.
#[derive(Clone, Debug, PartialEq)]
pub enum Cells<'a> {
    Numbers(Vec<f64>),
    Mixed(Vec<Cell<'a>>),
}

impl<'a> Cells<'a> {
    fn push(&mut self, cell: Cell<'a>) {
        match (&mut *self, cell) {
            (Cells::Numbers(v), Cell::Number(x)) => v.push(x),
            (Cells::Numbers(v), Cell::Empty) => v.push(f64::NAN),
            (Cells::Numbers(v), other) => {
                let mut mixed: Vec<Cell<'a>> = v
                    .iter()
                    .map(|x| {
                        if x.is_nan() {
                            Cell::Empty
                        } else {
                            Cell::Number(*x)
                        }
                    })
                    .collect();
                mixed.push(other);
                *self = Cells::Mixed(mixed);
            }
            (Cells::Mixed(v), cell) => v.push(cell),
        }
    }

    pub fn len(&self) -> usize {
        match self {
            Cells::Numbers(v) => v.len(),
            Cells::Mixed(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A column: its key as the file first writes it, and its cells.
#[derive(Clone, Debug, PartialEq)]
pub struct Column<'a> {
    pub name: String,
    pub cells: Cells<'a>,
}

/// A table: its key as the file writes it, how many records it has, and
/// its columns in the order first seen.
#[derive(Clone, Debug, PartialEq)]
pub struct Table<'a> {
    pub name: String,
    pub records: usize,
    pub columns: Vec<Column<'a>>,
}

/// A problem of the file's shape: table (None: the document), record (from
/// 1), key, and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    pub table: Option<String>,
    pub record: Option<usize>,
    pub key: Option<String>,
    pub message: String,
}

/// The document: its tables, its settings (key as written, value) if it
/// has a settings object, and the problems of its shape.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Document<'a> {
    pub tables: Vec<Table<'a>>,
    pub settings: Option<Vec<(String, Cell<'a>)>>,
    pub problems: Vec<Problem>,
}

/// Why the text is not JSON at all: line and column (from 1), and what.
#[derive(Clone, Debug, PartialEq)]
pub struct Unreadable {
    pub line: usize,
    pub column: usize,
    pub message: String,
}

/// Read a JSON document (UTF-8 bytes).
pub fn read(text: &[u8]) -> Result<Document<'_>, Unreadable> {
    let mut de = serde_json::Deserializer::from_slice(text);
    let doc = TopSeed
        .deserialize(&mut de)
        .and_then(|doc| de.end().map(|_| doc))
        .map_err(|e| unreadable(text, &e))?;
    Ok(doc)
}

fn unreadable(text: &[u8], e: &serde_json::Error) -> Unreadable {
    let (line, column) = (e.line(), e.column());
    let mut message = e.to_string();
    if let Some(k) = message.find(" at line ") {
        message.truncate(k);
    }
    // JavaScript's NaN and Infinity are no JSON (Python's json writes them).
    let at = offset(text, line, column).saturating_sub(1);
    let rest = &text[at.min(text.len())..];
    let rest = rest.strip_prefix(b"-").unwrap_or(rest);
    if rest.starts_with(b"NaN") || rest.starts_with(b"Infinity") {
        message = "NaN and Infinity are not JSON: leave the value out or write null".into();
    }
    Unreadable {
        line,
        column,
        message,
    }
}

/// The byte offset of a line and column (from 1).
fn offset(text: &[u8], line: usize, column: usize) -> usize {
    let mut start = 0;
    for _ in 1..line {
        match text[start..].iter().position(|&b| b == b'\n') {
            Some(k) => start += k + 1,
            None => break,
        }
    }
    start + column
}

fn fold(key: &str) -> String {
    key.trim().to_lowercase()
}

struct TopSeed;

impl<'de> DeserializeSeed<'de> for TopSeed {
    type Value = Document<'de>;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Document<'de>, D::Error> {
        d.deserialize_any(TopVisitor)
    }
}

struct TopVisitor;

impl<'de> Visitor<'de> for TopVisitor {
    type Value = Document<'de>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a JSON object with one key per table")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Document<'de>, A::Error> {
        let mut doc = Document::default();
        let mut seen: HashMap<String, ()> = HashMap::new();
        while let Some(key) = map.next_key::<String>()? {
            let folded = fold(&key);
            if seen.insert(folded.clone(), ()).is_some() {
                doc.problems.push(Problem {
                    table: None,
                    record: None,
                    key: None,
                    message: format!("the document gives '{folded}' twice"),
                });
                map.next_value::<IgnoredAny>()?;
                continue;
            }
            if folded == "settings" {
                let (settings, problems) = map.next_value_seed(SettingsSeed)?;
                doc.problems.extend(problems);
                doc.settings = settings;
            } else {
                let table = map.next_value_seed(TableSeed {
                    name: key.trim().to_string(),
                    problems: &mut doc.problems,
                })?;
                if let Some(t) = table {
                    doc.tables.push(t);
                }
            }
        }
        Ok(doc)
    }
}

/// A value that is not what was expected: skipped, its kind named.
macro_rules! refuse_others {
    ($on:ident) => {
        fn visit_bool<E: serde::de::Error>(self, _: bool) -> Result<Self::Value, E> {
            Ok(self.$on("true or false"))
        }
        fn visit_i64<E: serde::de::Error>(self, _: i64) -> Result<Self::Value, E> {
            Ok(self.$on("a number"))
        }
        fn visit_u64<E: serde::de::Error>(self, _: u64) -> Result<Self::Value, E> {
            Ok(self.$on("a number"))
        }
        fn visit_f64<E: serde::de::Error>(self, _: f64) -> Result<Self::Value, E> {
            Ok(self.$on("a number"))
        }
        fn visit_str<E: serde::de::Error>(self, _: &str) -> Result<Self::Value, E> {
            Ok(self.$on("text"))
        }
        fn visit_unit<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(self.$on("null"))
        }
    };
}

struct SettingsSeed;

type Settings<'a> = (Option<Vec<(String, Cell<'a>)>>, Vec<Problem>);

impl SettingsSeed {
    fn not_an_object<'a>(self, got: &str) -> Settings<'a> {
        (
            None,
            vec![Problem {
                table: Some("settings".into()),
                record: None,
                key: None,
                message: format!("expected an object of key: value, got {got}"),
            }],
        )
    }
}

impl<'de> DeserializeSeed<'de> for SettingsSeed {
    type Value = Settings<'de>;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Settings<'de>, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for SettingsSeed {
    type Value = Settings<'de>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object of settings")
    }
    refuse_others!(not_an_object);
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Settings<'de>, A::Error> {
        while seq.next_element::<IgnoredAny>()?.is_some() {}
        Ok(self.not_an_object("a list"))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Settings<'de>, A::Error> {
        let (mut out, mut problems) = (Vec::new(), Vec::new());
        let mut seen: HashMap<String, ()> = HashMap::new();
        while let Some(key) = map.next_key::<String>()? {
            let cell = map.next_value_seed(CellSeed)?;
            if seen.insert(fold(&key), ()).is_some() {
                problems.push(Problem {
                    table: Some("settings".into()),
                    record: None,
                    key: Some(key.trim().to_string()),
                    message: format!("setting '{}' is given twice", key.trim()),
                });
                continue;
            }
            out.push((key.trim().to_string(), cell));
        }
        Ok((Some(out), problems))
    }
}

struct TableSeed<'p> {
    name: String,
    problems: &'p mut Vec<Problem>,
}

impl TableSeed<'_> {
    fn not_a_list<'a>(self, got: &str) -> Option<Table<'a>> {
        self.problems.push(Problem {
            table: Some(self.name),
            record: None,
            key: None,
            message: format!("expected a list of row objects, got {got}"),
        });
        None
    }
}

impl<'de> DeserializeSeed<'de> for TableSeed<'_> {
    type Value = Option<Table<'de>>;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Option<Table<'de>>, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for TableSeed<'_> {
    type Value = Option<Table<'de>>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a list of row objects")
    }
    refuse_others!(not_a_list);
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Option<Table<'de>>, A::Error> {
        while map.next_entry::<IgnoredAny, IgnoredAny>()?.is_some() {}
        Ok(self.not_a_list("an object"))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Option<Table<'de>>, A::Error> {
        let mut table = Table {
            name: self.name,
            records: 0,
            columns: Vec::new(),
        };
        // Columns by their folded key, and by each spelling met (no folding
        // of a key already seen).
        let mut index: HashMap<String, usize> = HashMap::new();
        let mut spelt: HashMap<String, usize> = HashMap::new();
        while let Some(given) = seq.next_element_seed(RecordSeed)? {
            table.records += 1;
            let n = table.records;
            let Some(pairs) = given else {
                self.problems.push(Problem {
                    table: Some(table.name.clone()),
                    record: Some(n),
                    key: None,
                    message: "expected an object".into(),
                });
                for c in &mut table.columns {
                    c.cells.push(Cell::Empty);
                }
                continue;
            };
            let mut filled = vec![false; table.columns.len()];
            for (key, cell) in pairs {
                if let Some(&k) = spelt.get(key.as_ref()) {
                    if !filled[k] {
                        filled[k] = true;
                        table.columns[k].cells.push(cell);
                        continue;
                    }
                }
                let folded = fold(&key);
                let k = *index.entry(folded.clone()).or_insert_with(|| {
                    let mut cells = Cells::Numbers(Vec::with_capacity(n));
                    for _ in 1..n {
                        cells.push(Cell::Empty);
                    }
                    table.columns.push(Column {
                        name: key.trim().to_string(),
                        cells,
                    });
                    filled.push(false);
                    table.columns.len() - 1
                });
                if filled[k] {
                    self.problems.push(Problem {
                        table: Some(table.name.clone()),
                        record: Some(n),
                        key: Some(folded.clone()),
                        message: format!("the record gives '{}' twice", key.trim()),
                    });
                    continue;
                }
                spelt.insert(key.into_owned(), k);
                filled[k] = true;
                table.columns[k].cells.push(cell);
            }
            for (c, done) in table.columns.iter_mut().zip(filled) {
                if !done {
                    c.cells.push(Cell::Empty);
                }
            }
        }
        Ok(Some(table))
    }
}

/// A record: its (key, cell) pairs, or None if it is not an object.
struct RecordSeed;

type Pairs<'a> = Vec<(Cow<'a, str>, Cell<'a>)>;

impl RecordSeed {
    fn not_an_object<'a>(self, _: &str) -> Option<Pairs<'a>> {
        None
    }
}

impl<'de> DeserializeSeed<'de> for RecordSeed {
    type Value = Option<Pairs<'de>>;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for RecordSeed {
    type Value = Option<Pairs<'de>>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a row object")
    }
    refuse_others!(not_an_object);
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        while seq.next_element::<IgnoredAny>()?.is_some() {}
        Ok(None)
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        let mut out = Vec::new();
        while let Some(key) = map.next_key_seed(TextSeed)? {
            out.push((key, map.next_value_seed(CellSeed)?));
        }
        Ok(Some(out))
    }
}

/// A key, borrowed from the file where it has no escapes.
struct TextSeed;

impl<'de> DeserializeSeed<'de> for TextSeed {
    type Value = Cow<'de, str>;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Cow<'de, str>, D::Error> {
        d.deserialize_str(self)
    }
}

impl<'de> Visitor<'de> for TextSeed {
    type Value = Cow<'de, str>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a key")
    }
    fn visit_borrowed_str<E>(self, v: &'de str) -> Result<Cow<'de, str>, E> {
        Ok(Cow::Borrowed(v))
    }
    fn visit_str<E>(self, v: &str) -> Result<Cow<'de, str>, E> {
        Ok(Cow::Owned(v.to_string()))
    }
    fn visit_string<E>(self, v: String) -> Result<Cow<'de, str>, E> {
        Ok(Cow::Owned(v))
    }
}

struct CellSeed;

impl<'de> DeserializeSeed<'de> for CellSeed {
    type Value = Cell<'de>;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Cell<'de>, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for CellSeed {
    type Value = Cell<'de>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Cell<'de>, E> {
        Ok(Cell::Bool(v))
    }
    fn visit_i64<E>(self, v: i64) -> Result<Cell<'de>, E> {
        Ok(Cell::Number(v as f64))
    }
    fn visit_u64<E>(self, v: u64) -> Result<Cell<'de>, E> {
        Ok(Cell::Number(v as f64))
    }
    fn visit_f64<E>(self, v: f64) -> Result<Cell<'de>, E> {
        Ok(Cell::Number(v))
    }
    fn visit_borrowed_str<E>(self, v: &'de str) -> Result<Cell<'de>, E> {
        Ok(Cell::Text(Cow::Borrowed(v)))
    }
    fn visit_str<E>(self, v: &str) -> Result<Cell<'de>, E> {
        Ok(Cell::Text(Cow::Owned(v.to_string())))
    }
    fn visit_string<E>(self, v: String) -> Result<Cell<'de>, E> {
        Ok(Cell::Text(Cow::Owned(v)))
    }
    fn visit_unit<E>(self) -> Result<Cell<'de>, E> {
        Ok(Cell::Empty)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Cell<'de>, A::Error> {
        while seq.next_element::<IgnoredAny>()?.is_some() {}
        Ok(Cell::Nested("a list"))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Cell<'de>, A::Error> {
        while map.next_entry::<IgnoredAny, IgnoredAny>()?.is_some() {}
        Ok(Cell::Nested("an object"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_of_numbers_stay_numbers_and_others_are_kept_as_they_are() {
        let doc = read(
            br#"{"Points": [{"id": "A", "X_mm": 1.5}, {"id": "B", "x_mm": null, "note": [1]},
                            {"id": 7, "x_mm": "2,5"}],
                 "settings": {"Datum": "free"}}"#,
        )
        .unwrap();
        assert!(doc.problems.is_empty(), "{:?}", doc.problems);
        let t = &doc.tables[0];
        assert_eq!((t.name.as_str(), t.records), ("Points", 3));
        let names: Vec<_> = t.columns.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["id", "X_mm", "note"]);
        assert_eq!(
            t.columns[0].cells,
            Cells::Mixed(vec![
                Cell::Text("A".into()),
                Cell::Text("B".into()),
                Cell::Number(7.0)
            ])
        );
        assert_eq!(
            t.columns[1].cells,
            Cells::Mixed(vec![
                Cell::Number(1.5),
                Cell::Empty,
                Cell::Text("2,5".into())
            ])
        );
        assert_eq!(
            t.columns[2].cells,
            Cells::Mixed(vec![Cell::Empty, Cell::Nested("a list"), Cell::Empty])
        );
        assert_eq!(
            doc.settings,
            Some(vec![("Datum".into(), Cell::Text("free".into()))])
        );
        let numbers = read(br#"{"t": [{"a": 1}, {}, {"a": 2e3}]}"#).unwrap();
        match &numbers.tables[0].columns[0].cells {
            Cells::Numbers(v) => assert_eq!((v[0], v[1].is_nan(), v[2]), (1.0, true, 2000.0)),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn problems_of_shape_are_located() {
        let doc = read(
            br#"{"t": [{"a": 1, "A": 2}, 3], "T": [], "u": {"a": 1},
                 "settings": {"datum": "free", "DATUM": "track"}}"#,
        )
        .unwrap();
        let p: Vec<_> = doc
            .problems
            .iter()
            .map(|p| (p.table.as_deref(), p.record, p.message.as_str()))
            .collect();
        assert_eq!(
            p,
            [
                (Some("t"), Some(1), "the record gives 'A' twice"),
                (Some("t"), Some(2), "expected an object"),
                (None, None, "the document gives 't' twice"),
                (
                    Some("u"),
                    None,
                    "expected a list of row objects, got an object"
                ),
                (Some("settings"), None, "setting 'DATUM' is given twice"),
            ]
        );
    }

    #[test]
    fn what_is_not_json_is_located() {
        let e = read(b"{\"t\": [\n {\"a\": NaN}]}").unwrap_err();
        assert_eq!(
            (e.line, e.message.as_str()),
            (
                2,
                "NaN and Infinity are not JSON: leave the value out or write null"
            )
        );
        let e = read(b"{\"t\": [{\"a\": 1e999}]}").unwrap_err();
        assert!(e.message.contains("number out of range"), "{e:?}");
        // Nested 100 000 deep: skipped without recursion (a cell that is a list).
        let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
        let text = format!("{{\"t\": [{{\"a\": {deep}}}]}}");
        let doc = read(text.as_bytes()).unwrap();
        assert_eq!(
            doc.tables[0].columns[0].cells,
            Cells::Mixed(vec![Cell::Nested("a list")])
        );
        let e = read(b"[1, 2]").unwrap_err();
        assert!(
            e.message.contains("a JSON object with one key per table"),
            "{e:?}"
        );
    }
}
