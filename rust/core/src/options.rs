//! Options as the core takes them, declared once: every choice is an enum
//! with its names ([`Choice`], made by [`choice!`]), and every setting of a
//! document is a [`Spec`] with its kind, default, range and meaning. The
//! Python layer's schema, templates and command line take their lists and
//! defaults from here; [`parse`] checks given settings against the specs and
//! locates every problem.

use crate::{Error, InputProblem, Result};

/// An option whose value is one of a fixed set of names.
pub trait Choice: Copy + Sized + 'static {
    /// The option's name in messages, e.g. `datum`.
    const OPTION: &'static str;
    /// Every value, in the order they are listed to users.
    const ALL: &'static [Self];
    fn as_str(&self) -> &'static str;

    fn names() -> Vec<&'static str> {
        Self::ALL.iter().map(Self::as_str).collect()
    }

    /// The value named `text` (case and surrounding blanks ignored).
    fn parse(text: &str) -> Result<Self> {
        let wanted = text.trim().to_lowercase();
        Self::ALL
            .iter()
            .copied()
            .find(|c| c.as_str() == wanted)
            .ok_or_else(|| Error::UnknownOption {
                option: Self::OPTION,
                value: text.to_string(),
                expected: Self::names(),
            })
    }
}

/// Declares an enum of named choices: `Choice`, `FromStr` and `Display`.
#[macro_export]
macro_rules! choice {
    (
        $(#[$meta:meta])*
        pub enum $name:ident : $option:literal {
            $($(#[$vmeta:meta])* $variant:ident = $text:literal),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum $name {
            $($(#[$vmeta])* $variant),+
        }

        impl $name {
            /// Every value, in the order they are listed to users.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The value's name.
            pub fn as_str(&self) -> &'static str {
                match self {
                    $($name::$variant => $text),+
                }
            }
        }

        impl $crate::options::Choice for $name {
            const OPTION: &'static str = $option;
            const ALL: &'static [Self] = $name::ALL;
            fn as_str(&self) -> &'static str {
                $name::as_str(self)
            }
        }

        impl std::str::FromStr for $name {
            type Err = $crate::Error;
            fn from_str(s: &str) -> $crate::Result<Self> {
                <Self as $crate::options::Choice>::parse(s)
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str($crate::options::Choice::as_str(self))
            }
        }
    };
}

/// A setting's value as given.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Bool(bool),
    Int(i64),
    Number(f64),
    Text(String),
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Bool(b) => write!(f, "{b}"),
            Value::Int(i) => write!(f, "{i}"),
            Value::Number(x) => write!(f, "{x}"),
            Value::Text(t) => write!(f, "'{t}'"),
        }
    }
}

/// What kind of value a setting takes.
#[derive(Clone, Copy, Debug)]
pub enum Kind {
    Bool,
    Int,
    Number,
    Text,
    /// One of the names the function lists (a [`Choice`]'s `names`).
    Choice(fn() -> Vec<&'static str>),
}

impl Kind {
    /// The kind's name in the schema the Python layer reads.
    pub fn as_str(&self) -> &'static str {
        match self {
            Kind::Bool => "bool",
            Kind::Int => "int",
            Kind::Number => "number",
            Kind::Text => "text",
            Kind::Choice(_) => "choice",
        }
    }

    pub fn choices(&self) -> Vec<&'static str> {
        match self {
            Kind::Choice(names) => names(),
            _ => Vec::new(),
        }
    }

    fn expected(&self) -> String {
        match self {
            Kind::Bool => "true or false".into(),
            Kind::Int => "a whole number".into(),
            Kind::Number => "a number".into(),
            Kind::Text => "text".into(),
            Kind::Choice(names) => format!("one of {}", names().join(", ")),
        }
    }
}

/// The values a number setting may take (both ends included unless said).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Range {
    Any,
    /// Greater than 0.
    Positive,
    /// 0 or more.
    NonNegative,
    /// Strictly between 0 and 1 (a probability that is neither 0 nor 1).
    Probability,
    Between(f64, f64),
}

impl Range {
    fn refuses(&self, x: f64) -> Option<String> {
        let ok = match self {
            Range::Any => true,
            Range::Positive => x > 0.0,
            Range::NonNegative => x >= 0.0,
            Range::Probability => x > 0.0 && x < 1.0,
            Range::Between(lo, hi) => (*lo..=*hi).contains(&x),
        };
        (!ok).then(|| match self {
            Range::Any => unreachable!(),
            Range::Positive => "must be greater than 0".to_string(),
            Range::NonNegative => "must not be negative".to_string(),
            Range::Probability => "must lie strictly between 0 and 1".to_string(),
            Range::Between(lo, hi) => format!("must be between {} and {}", bound(*lo), bound(*hi)),
        })
    }

    /// The range as the schema states it: (low, high, low_open, high_open).
    pub fn bounds(&self) -> (f64, f64, bool, bool) {
        match self {
            Range::Any => (f64::NEG_INFINITY, f64::INFINITY, true, true),
            Range::Positive => (0.0, f64::INFINITY, true, true),
            Range::NonNegative => (0.0, f64::INFINITY, false, true),
            Range::Probability => (0.0, 1.0, true, true),
            Range::Between(lo, hi) => (*lo, *hi, false, false),
        }
    }
}

/// A range's bound as people write it: 1000, 0.25, 1e8, 1e-12.
fn bound(x: f64) -> String {
    if x != 0.0 && !(1e-3..1e5).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// One setting of a document: its key, kind, default (`None`: unset unless
/// given), the range of its values and what it means.
#[derive(Clone, Debug)]
pub struct Spec {
    pub key: &'static str,
    pub kind: Kind,
    pub default: Option<Value>,
    pub range: Range,
    pub help: &'static str,
}

impl Spec {
    pub fn new(key: &'static str, kind: Kind, default: Option<Value>, help: &'static str) -> Spec {
        Spec {
            key,
            kind,
            default,
            range: Range::Any,
            help,
        }
    }

    /// A choice setting of `T`, its default `default`.
    pub fn choice<T: Choice>(key: &'static str, default: T, help: &'static str) -> Spec {
        Spec::new(
            key,
            Kind::Choice(T::names),
            Some(Value::Text(default.as_str().into())),
            help,
        )
    }

    pub fn number(key: &'static str, default: f64, range: Range, help: &'static str) -> Spec {
        Spec {
            range,
            ..Spec::new(key, Kind::Number, Some(Value::Number(default)), help)
        }
    }

    pub fn int(key: &'static str, default: i64, range: Range, help: &'static str) -> Spec {
        Spec {
            range,
            ..Spec::new(key, Kind::Int, Some(Value::Int(default)), help)
        }
    }

    pub fn bool(key: &'static str, default: bool, help: &'static str) -> Spec {
        Spec::new(key, Kind::Bool, Some(Value::Bool(default)), help)
    }

    /// The given value as this setting's kind, or why it cannot be.
    fn accept(&self, value: &Value) -> std::result::Result<Value, String> {
        let refused = || format!("expected {}, got {value}", self.kind.expected());
        let number = |x: f64| -> std::result::Result<f64, String> {
            if !x.is_finite() {
                return Err(format!(
                    "expected {}, got {value} (not finite)",
                    self.kind.expected()
                ));
            }
            match self.range.refuses(x) {
                Some(why) => Err(format!("{value} {why}")),
                None => Ok(x),
            }
        };
        match (self.kind, value) {
            (Kind::Bool, Value::Bool(_)) => Ok(value.clone()),
            // A spreadsheet's 1 and 0 for true and false.
            (Kind::Bool, Value::Int(i @ (0 | 1))) => Ok(Value::Bool(*i == 1)),
            (Kind::Bool, Value::Number(x)) if *x == 0.0 || *x == 1.0 => Ok(Value::Bool(*x == 1.0)),
            (Kind::Int, Value::Int(i)) => number(*i as f64).map(|_| value.clone()),
            (Kind::Int, Value::Number(x)) if x.fract() == 0.0 && x.abs() < 9.0e15 => {
                number(*x).map(|x| Value::Int(x as i64))
            }
            (Kind::Int, Value::Number(x)) if x.is_finite() && x.fract() == 0.0 => {
                Err(format!("{value} is too large"))
            }
            (Kind::Number, Value::Number(x)) => number(*x).map(Value::Number),
            (Kind::Number, Value::Int(i)) => number(*i as f64).map(Value::Number),
            (Kind::Text, Value::Text(t)) => Ok(Value::Text(t.trim().to_string())),
            (Kind::Choice(names), Value::Text(t)) => {
                let wanted = t.trim().to_lowercase();
                if names().contains(&wanted.as_str()) {
                    Ok(Value::Text(wanted))
                } else {
                    Err(refused())
                }
            }
            _ => Err(refused()),
        }
    }
}

crate::choice! {
    /// How text cells write numbers: which character is the decimal mark.
    pub enum DecimalSeparator: "decimal_separator" {
        /// A point is the decimal mark; a comma too, unless it is followed by
        /// exactly three digits (4,040: 4.040 or 4040?), which is refused.
        Auto = "auto",
        /// The point is the decimal mark; commas separate thousands.
        Point = "point",
        /// The comma is the decimal mark; points separate thousands.
        Comma = "comma",
    }
}

/// The settings every document has: how its cells are read.
pub fn reading_specs() -> Vec<Spec> {
    vec![Spec::choice(
        "decimal_separator",
        DecimalSeparator::Auto,
        "the decimal mark of numbers typed as text: auto (a point, or a comma unless followed by exactly \
         three digits, which is ambiguous and refused), point or comma",
    )]
}

/// Settings checked against their specs: every given key known (case
/// ignored), every value of its kind and in its range; a later value of a
/// key replaces an earlier one (a document's, then the arguments').
#[derive(Debug)]
pub struct Settings<'s> {
    specs: &'s [Spec],
    values: Vec<Option<Value>>,
    /// Where each setting came from: its index in the given list.
    given_at: Vec<Option<usize>>,
    pub problems: Vec<InputProblem>,
}

/// The table name settings problems carry.
pub const SETTINGS: &str = "settings";

/// Check `given` (key, value) against `specs`; the problems are located in
/// table `settings` at the index of the entry in `given`.
pub fn parse<'s>(specs: &'s [Spec], given: &[(String, Value)]) -> Settings<'s> {
    let mut values: Vec<Option<Value>> = specs.iter().map(|s| s.default.clone()).collect();
    let mut given_at = vec![None; specs.len()];
    let mut problems = Vec::new();
    for (row, (key, value)) in given.iter().enumerate() {
        let wanted = key.trim().to_lowercase();
        let Some(k) = specs.iter().position(|s| s.key == wanted) else {
            let hint = nearest(&wanted, specs.iter().map(|s| s.key))
                .map_or(String::new(), |n| format!("; did you mean '{n}'?"));
            let known: Vec<&str> = specs.iter().map(|s| s.key).collect();
            problems.push(InputProblem::at(
                SETTINGS,
                row,
                Some("key"),
                format!(
                    "unknown setting '{key}'{hint} (known: {})",
                    known.join(", ")
                ),
            ));
            continue;
        };
        match specs[k].accept(value) {
            Ok(v) => {
                values[k] = Some(v);
                given_at[k] = Some(row);
            }
            Err(why) => problems.push(InputProblem::at(
                SETTINGS,
                row,
                Some("value"),
                format!("setting '{}': {why}", specs[k].key),
            )),
        }
    }
    Settings {
        specs,
        values,
        given_at,
        problems,
    }
}

/// The known name closest to `key` by edit distance, if it is close.
fn nearest<'a>(key: &str, known: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    known
        .map(|k| (strsim::damerau_levenshtein(key, k), k))
        .filter(|(d, k)| *d <= 2.max(k.len() / 4))
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}

impl Settings<'_> {
    fn get(&self, key: &str) -> Option<&Value> {
        let k = self
            .specs
            .iter()
            .position(|s| s.key == key)
            .unwrap_or_else(|| panic!("no setting '{key}' is declared"));
        self.values[k].as_ref()
    }

    pub fn bool(&self, key: &str) -> bool {
        matches!(self.get(key), Some(Value::Bool(true)))
    }

    pub fn int(&self, key: &str) -> i64 {
        match self.get(key) {
            Some(Value::Int(i)) => *i,
            _ => 0,
        }
    }

    pub fn number(&self, key: &str) -> Option<f64> {
        match self.get(key) {
            Some(Value::Number(x)) => Some(*x),
            Some(Value::Int(i)) => Some(*i as f64),
            _ => None,
        }
    }

    pub fn text(&self, key: &str) -> Option<&str> {
        match self.get(key) {
            Some(Value::Text(t)) => Some(t),
            _ => None,
        }
    }

    /// A choice setting's value (its default when not given or refused).
    pub fn choice<T: Choice>(&self, key: &str) -> T {
        self.text(key)
            .and_then(|t| T::parse(t).ok())
            .or_else(|| {
                let spec = self.specs.iter().find(|s| s.key == key)?;
                match &spec.default {
                    Some(Value::Text(t)) => T::parse(t).ok(),
                    _ => None,
                }
            })
            .unwrap_or(T::ALL[0])
    }

    /// Whether `key` was given (not its default).
    pub fn given(&self, key: &str) -> bool {
        self.row_of(key).is_some()
    }

    /// The index in the given list of the entry that set `key`.
    pub fn row_of(&self, key: &str) -> Option<usize> {
        let k = self.specs.iter().position(|s| s.key == key)?;
        self.given_at[k]
    }

    /// A problem of the setting `key` (at its entry if it was given).
    pub fn problem(&self, key: &str, reason: impl Into<String>) -> InputProblem {
        InputProblem {
            table: SETTINGS.into(),
            row: self.row_of(key),
            column: Some(if self.given(key) { "value" } else { key }.to_string()),
            reason: reason.into(),
        }
    }

    /// Every problem found, as an error, or nothing.
    pub fn check(&mut self) -> Result<()> {
        Error::check(std::mem::take(&mut self.problems))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    crate::choice! {
        /// A test choice.
        pub enum Colour: "colour" { Red = "red", Green = "green" }
    }

    fn specs() -> Vec<Spec> {
        vec![
            Spec::choice("colour", Colour::Green, "a colour"),
            Spec::number("confidence", 0.95, Range::Probability, "p"),
            Spec::int("max_iterations", 50, Range::Between(1.0, 1e4), "n"),
            Spec::bool("snooping", false, "b"),
        ]
    }

    fn given(pairs: &[(&str, Value)]) -> Vec<(String, Value)> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect()
    }

    #[test]
    fn defaults_values_and_overrides() {
        let specs = specs();
        let s = parse(&specs, &[]);
        assert!(s.problems.is_empty());
        assert_eq!(s.choice::<Colour>("colour"), Colour::Green);
        assert_eq!(s.number("confidence"), Some(0.95));
        let s = parse(
            &specs,
            &given(&[
                ("Colour", Value::Text(" RED ".into())),
                ("max_iterations", Value::Number(20.0)),
                ("max_iterations", Value::Int(30)),
            ]),
        );
        assert!(s.problems.is_empty(), "{:?}", s.problems);
        assert_eq!(s.choice::<Colour>("colour"), Colour::Red);
        assert_eq!(s.int("max_iterations"), 30);
        assert_eq!(s.row_of("max_iterations"), Some(2));
    }

    #[test]
    fn every_problem_is_located_and_named() {
        let specs = specs();
        let s = parse(
            &specs,
            &given(&[
                ("colur", Value::Text("red".into())),
                ("confidence", Value::Number(1.0)),
                ("max_iterations", Value::Number(2.5)),
                ("snooping", Value::Text("false".into())),
                ("colour", Value::Text("blue".into())),
            ]),
        );
        let p = &s.problems;
        assert_eq!(p.len(), 5, "{p:?}");
        assert_eq!((p[0].row, p[0].column.as_deref()), (Some(0), Some("key")));
        assert!(
            p[0].reason.contains("did you mean 'colour'"),
            "{}",
            p[0].reason
        );
        assert!(p[1].reason.contains("strictly between 0 and 1"));
        assert!(p[2].reason.contains("a whole number"));
        assert!(p[3].reason.contains("true or false"));
        assert!(p[4].reason.contains("one of red, green"));
        assert!(p[1..].iter().all(|q| q.column.as_deref() == Some("value")));
    }

    #[test]
    fn a_spreadsheet_one_and_zero_are_true_and_false() {
        let specs = specs();
        let s = parse(&specs, &given(&[("snooping", Value::Number(0.0))]));
        assert!(s.problems.is_empty(), "{:?}", s.problems);
        assert!(!s.bool("snooping"));
        let s = parse(&specs, &given(&[("snooping", Value::Int(1))]));
        assert!(s.bool("snooping"));
        let s = parse(&specs, &given(&[("snooping", Value::Number(2.0))]));
        assert!(s.problems[0].reason.contains("true or false"));
    }

    #[test]
    fn choices_parse_and_refuse() {
        assert_eq!("green".parse::<Colour>().unwrap(), Colour::Green);
        let e = "blue".parse::<Colour>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown colour 'blue'; expected one of red, green"
        );
    }
}
