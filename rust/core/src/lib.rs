//! metronet-core: geometry, estimators and uncertainty for large-scale
//! dimensional metrology. Pure Rust: may not import pyo3, numpy or do file I/O.
//!
//! Conventions (units, frames, transform direction, angle senses) are fixed
//! once in [`conventions`]; the sources cited as [Key] are listed in
//! docs/bibliography.md.
#![forbid(unsafe_code)]

pub mod angles;
pub mod conventions;
pub mod error;
pub mod helmert;
pub mod network;
pub mod options;
pub mod parallel;
pub mod snooping;
pub mod solve;
pub mod statistics;
pub mod table;
pub mod target;
pub mod transform;

/// The vector trigonometric kernels of the laser-target poses (its own crate: it
/// holds the project's `unsafe` code).
pub use metronet_vecmath as trig;

pub use error::{Error, InputProblem, Result};
