//! The core's one error type. Every variant carries the data a user needs to
//! find the problem; the Python layer maps each variant to its own subclass
//! of `metronet.MetronetError` carrying the same fields (see [`Error::kind`]).

use thiserror::Error;

/// One located problem in an input: the table (or the argument array, or
/// `settings`), the row (0-based, in the order given; `None`: the table or
/// setting as a whole) and the column to blame, if one is.
#[derive(Clone, Debug, PartialEq)]
pub struct InputProblem {
    pub table: String,
    pub row: Option<usize>,
    pub column: Option<String>,
    pub reason: String,
}

impl InputProblem {
    /// A problem in `column` of row `row` of `table`.
    pub fn at(table: &str, row: usize, column: Option<&str>, reason: impl Into<String>) -> Self {
        InputProblem {
            table: table.to_string(),
            row: Some(row),
            column: column.map(str::to_string),
            reason: reason.into(),
        }
    }

    /// A problem of a table (or argument) as a whole, or of one of its columns.
    pub fn of(table: &str, column: Option<&str>, reason: impl Into<String>) -> Self {
        InputProblem {
            table: table.to_string(),
            row: None,
            column: column.map(str::to_string),
            reason: reason.into(),
        }
    }
}

impl std::fmt::Display for InputProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.table)?;
        if let Some(row) = self.row {
            write!(f, " [{row}]")?;
        }
        if let Some(column) = &self.column {
            write!(f, " {column}")?;
        }
        write!(f, ": {}", self.reason)
    }
}

#[derive(Clone, Debug, Error, PartialEq)]
pub enum Error {
    /// The arrays given do not have matching shapes.
    #[error("{what}: expected {expected}, got {got}")]
    ShapeMismatch {
        what: String,
        expected: usize,
        got: usize,
    },
    /// Values that cannot be used (references to nothing, readings that
    /// contradict each other, values out of range), every one located.
    #[error("invalid input: {}", problems.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("; "))]
    InvalidInput { problems: Vec<InputProblem> },
    /// Fewer points than the model has parameters to determine.
    #[error("the {model} model needs at least {needed} points, {given} given")]
    TooFewPoints {
        model: &'static str,
        needed: usize,
        given: usize,
    },
    /// The geometry leaves motions of the solution free (a datum defect).
    #[error("the data leave undetermined: {}", free_motions.join(", "))]
    DatumDefect { free_motions: Vec<String> },
    /// The normal matrix cannot be factorised: its rank is below its size.
    #[error("the normal matrix is singular (rank {rank} of {n})")]
    SingularNormalMatrix { rank: usize, n: usize },
    /// An option value that the core does not know.
    #[error("unknown {option} '{value}'; expected one of {}", expected.join(", "))]
    UnknownOption {
        option: &'static str,
        value: String,
        expected: Vec<&'static str>,
    },
    /// Options that cannot be used together.
    #[error("{} and {} cannot be used together: {reason}", options[0], options[1])]
    ConflictingOptions {
        options: [&'static str; 2],
        reason: String,
    },
}

impl Error {
    /// A stable name of the variant, used by the Python layer to choose the
    /// exception class.
    pub fn kind(&self) -> &'static str {
        match self {
            Error::ShapeMismatch { .. } => "ShapeMismatch",
            Error::InvalidInput { .. } => "InvalidInput",
            Error::TooFewPoints { .. } => "TooFewPoints",
            Error::DatumDefect { .. } => "DatumDefect",
            Error::SingularNormalMatrix { .. } => "SingularNormalMatrix",
            Error::UnknownOption { .. } => "UnknownOption",
            Error::ConflictingOptions { .. } => "ConflictingOptions",
        }
    }

    /// Every variant's `kind`, so that the binding's mapping can be tested
    /// to be complete.
    pub const KINDS: [&'static str; 7] = [
        "ShapeMismatch",
        "InvalidInput",
        "TooFewPoints",
        "DatumDefect",
        "SingularNormalMatrix",
        "UnknownOption",
        "ConflictingOptions",
    ];

    /// The problems of an input, as an error if there are any.
    pub fn check(problems: Vec<InputProblem>) -> Result<()> {
        if problems.is_empty() {
            Ok(())
        } else {
            Err(Error::InvalidInput { problems })
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;
