//! The settings of a station transformation, declared once ([`specs`]) and
//! resolved into [`TransformSettings`].

use super::{Method, Model, Options};
use crate::options::{self, Range, Spec, Value};
use crate::snooping::Snooping;
use crate::Result;

/// Every setting of a transformation document (and keyword of the API).
pub fn specs() -> Vec<Spec> {
    let mut out = declared();
    out.extend(crate::options::reading_specs());
    out
}

fn declared() -> Vec<Spec> {
    let o = Options::default();
    vec![
        Spec::choice(
            "model",
            Model::Similarity,
            "rigid (6), similarity (7) or affine (12 parameters)",
        ),
        Spec::choice(
            "method",
            Method::Wtls,
            "ls: errors in target, unit weights; wls: errors in target, weighted; \
             wtls: errors in both frames (errors-in-variables)",
        ),
        Spec::int(
            "max_iterations",
            o.max_iterations as i64,
            Range::Between(1.0, 10_000.0),
            "solver iteration limit",
        ),
        Spec::number(
            "tolerance",
            o.tolerance,
            Range::Between(1e-15, 1e-2),
            "largest dimensionless parameter step at convergence",
        ),
        Spec::number(
            "confidence",
            o.confidence,
            Range::Probability,
            "for the global test",
        ),
        Spec::bool(
            "snooping",
            false,
            "data snooping: remove the common point that does not fit, one at a time",
        ),
        Spec::number(
            "significance",
            0.001,
            Range::Probability,
            "significance of each point's test",
        ),
        Spec::int(
            "max_rejections",
            3,
            Range::Between(0.0, 1.0e6),
            "most common points data snooping may remove",
        ),
    ]
}

/// A transformation's settings, resolved.
#[derive(Clone, Copy, Debug)]
pub struct TransformSettings {
    pub model: Model,
    pub method: Method,
    pub options: Options,
    pub snooping: Option<Snooping>,
}

impl Default for TransformSettings {
    fn default() -> Self {
        TransformSettings::from_values(&[]).expect("the declared defaults are valid")
    }
}

impl TransformSettings {
    /// The settings `given` (key, value) over the declared defaults, checked;
    /// problems are located in table `settings` at the entry's index.
    pub fn from_values(given: &[(String, Value)]) -> Result<TransformSettings> {
        let specs = specs();
        let mut s = options::parse(&specs, given);
        s.check()?;
        Ok(TransformSettings {
            model: s.choice("model"),
            method: s.choice("method"),
            options: Options {
                max_iterations: s.int("max_iterations") as usize,
                tolerance: s.number("tolerance").unwrap_or(1e-12),
                confidence: s.number("confidence").unwrap_or(0.95),
            },
            snooping: s.bool("snooping").then(|| Snooping {
                significance: s.number("significance").unwrap_or(0.001),
                max_rejections: s.int("max_rejections") as usize,
            }),
        })
    }
}
