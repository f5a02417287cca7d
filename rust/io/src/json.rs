//! Tables as JSON: a table of rows as a list of row objects (one a line),
//! a record as one object, a list table as the list of its one column.
//! Numbers in their shortest round-trip form; NaN and infinities as null
//! (JSON has neither); a fixed-width or list column as an array.

use metronet_core::table::{Shape, Table, Values};
use std::fmt::Write;

/// A number in JSON: shortest round-trip digits, null if not finite.
pub fn number(out: &mut String, x: f64) {
    if x.is_finite() {
        out.push_str(ryu::Buffer::new().format_finite(x));
    } else {
        out.push_str("null");
    }
}

/// A JSON string literal.
pub fn string(out: &mut String, s: &str) {
    out.push('"');
    if !s.bytes().any(|b| b == b'"' || b == b'\\' || b < 0x20) {
        out.push_str(s);
        out.push('"');
        return;
    }
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

fn numbers(out: &mut String, v: &[f64]) {
    out.push('[');
    for (i, x) in v.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        number(out, *x);
    }
    out.push(']');
}

/// The value of `values` at `row`.
fn cell(out: &mut String, values: &Values, row: usize) {
    match values {
        Values::Number(v) => number(out, v[row]),
        Values::Integer(v) => {
            let _ = write!(out, "{}", v[row]);
        }
        Values::Text(v) => match &v[row] {
            Some(s) => string(out, s),
            None => out.push_str("null"),
        },
        Values::Bool(v) => out.push_str(match v[row] {
            Some(true) => "true",
            Some(false) => "false",
            None => "null",
        }),
        Values::Vectors { width, values } => numbers(out, &values[row * width..(row + 1) * width]),
        Values::Lists(v) => numbers(out, &v[row]),
    }
}

/// Row `row` of `t` as an object, each key written before as `keys` holds
/// it (`"name": `, after the first with its comma).
fn object(out: &mut String, t: &Table, keys: &[String], row: usize) {
    out.push('{');
    for (c, key) in t.columns.iter().zip(keys) {
        out.push_str(key);
        cell(out, &c.values, row);
    }
    out.push('}');
}

/// The keys of `t`'s row objects as `object` writes them.
fn keys(t: &Table) -> Vec<String> {
    (t.columns.iter().enumerate())
        .map(|(k, c)| {
            let mut key = String::from(if k > 0 { ", " } else { "" });
            string(&mut key, &c.name);
            key.push_str(": ");
            key
        })
        .collect()
}

/// `t` as JSON, its lines after the first indented by `indent` spaces.
pub fn table(out: &mut String, t: &Table, indent: usize) {
    table_spilling(out, t, indent, &mut |_| {});
}

/// `table`, handing `out` to `spill` every few thousand rows (which may
/// write it out and clear it): a million rows never one string.
pub fn table_spilling(
    out: &mut String,
    t: &Table,
    indent: usize,
    spill: &mut dyn FnMut(&mut String),
) {
    let pad = " ".repeat(indent + 1);
    match t.shape {
        Shape::Record => {
            if t.columns.is_empty() {
                out.push_str("{}");
                return;
            }
            out.push_str("{\n");
            for (k, c) in t.columns.iter().enumerate() {
                out.push_str(&pad);
                string(out, &c.name);
                out.push_str(": ");
                cell(out, &c.values, 0);
                out.push_str(if k + 1 < t.columns.len() { ",\n" } else { "\n" });
            }
            out.push_str(&" ".repeat(indent));
            out.push('}');
        }
        Shape::Rows => {
            let n = t.rows();
            if n == 0 {
                out.push_str("[]");
                return;
            }
            out.push_str("[\n");
            let keys = keys(t);
            for row in 0..n {
                out.push_str(&pad);
                object(out, t, &keys, row);
                out.push_str(if row + 1 < n { ",\n" } else { "\n" });
                if row % 4096 == 4095 {
                    spill(out);
                }
            }
            out.push_str(&" ".repeat(indent));
            out.push(']');
        }
        Shape::List => {
            let Some(c) = t.columns.first() else {
                out.push_str("[]");
                return;
            };
            let n = c.values.len();
            if n == 0 {
                out.push_str("[]");
                return;
            }
            out.push_str("[\n");
            for row in 0..n {
                out.push_str(&pad);
                cell(out, &c.values, row);
                out.push_str(if row + 1 < n { ",\n" } else { "\n" });
            }
            out.push_str(&" ".repeat(indent));
            out.push(']');
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use metronet_core::table::Record;

    #[test]
    fn rows_record_and_list() {
        let mut t = Table::new("points", Shape::Rows);
        t.text("id", vec![Some("P\"1".into()), None])
            .number("x_mm", "mm", vec![1.5, f64::NAN])
            .vectors("e", "mm", 2, vec![1.0, 2.0, 3.0, 0.1])
            .bool("ok", vec![Some(true), None]);
        let mut out = String::new();
        table(&mut out, &t, 1);
        assert_eq!(
            out,
            "[\n  {\"id\": \"P\\\"1\", \"x_mm\": 1.5, \"e\": [1.0, 2.0], \"ok\": true},\n  \
             {\"id\": null, \"x_mm\": null, \"e\": [3.0, 0.1], \"ok\": null}\n ]"
        );
        let mut r = Record::new("summary");
        r.number("sigma0", "", 0.98)
            .integer("dof", 12)
            .list("h", "", vec![]);
        let mut out = String::new();
        table(&mut out, &r.table(), 0);
        assert_eq!(out, "{\n \"sigma0\": 0.98,\n \"dof\": 12,\n \"h\": []\n}");
        let mut l = Table::new("unchecked", Shape::List);
        l.text("o", vec![Some("a".into())]);
        let mut out = String::new();
        table(&mut out, &l, 0);
        assert_eq!(out, "[\n \"a\"\n]");
    }
}
