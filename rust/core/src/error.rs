//! The core's one error type. Every variant carries the data a user needs to
//! find the problem; the Python layer maps each variant to a subclass of
//! `metronet.MetronetError` (see `error_kind`).

use thiserror::Error;

/// One located problem in the input arrays (index of the point, which side).
#[derive(Clone, Debug, PartialEq)]
pub struct InputProblem {
    /// What the value belongs to, for example `source` or `target covariance`.
    pub field: String,
    /// Zero-based index of the point (row) in that array.
    pub index: usize,
    pub reason: String,
}

impl std::fmt::Display for InputProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} [{}]: {}", self.field, self.index, self.reason)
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
    /// Values that cannot be used (not finite, covariance not positive definite).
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
    /// The normal matrix cannot be factorised.
    #[error("the normal matrix is singular (rank {rank} of {n})")]
    SingularNormalMatrix { rank: usize, n: usize },
    /// An option value that the core does not know.
    #[error("unknown {option} '{value}'; expected one of {expected}")]
    UnknownOption {
        option: &'static str,
        value: String,
        expected: &'static str,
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
        }
    }

    /// Every variant's `kind`, so that the binding's mapping can be tested
    /// to be complete.
    pub const KINDS: [&'static str; 6] = [
        "ShapeMismatch",
        "InvalidInput",
        "TooFewPoints",
        "DatumDefect",
        "SingularNormalMatrix",
        "UnknownOption",
    ];
}

pub type Result<T> = std::result::Result<T, Error>;
