//! metronet-core: geometry, estimators and uncertainty for large-scale
//! dimensional metrology. Pure Rust: may not import pyo3, numpy or do file I/O.
//!
//! Conventions (units, frames, transform direction, angle senses) are fixed
//! once in [`conventions`].

pub mod conventions;
pub mod error;
pub mod helmert;
pub mod network;
pub mod target;
pub mod transform;
pub mod trig;

pub use error::{Error, InputProblem, Result};
