//! Network adjustment of combined laser-tracker and total-station networks
//! ([LiQuLi2020]), rigorous and sparse. Conventions: [`crate::conventions`].
//!
//! A document's tables ([`input`]) become a [`Network`]; its settings
//! ([`settings`]) become [`Settings`]; [`adjust`] (or [`plan::pre_analysis`])
//! gives an [`Adjustment`], whose result tables [`report`] builds.

mod adjust;
mod datum;
mod defect;
mod dimension;
mod initial;
pub mod input;
pub mod model;
pub mod monte_carlo;
pub mod plan;
mod problem;
mod quality;
pub mod report;
mod result;
mod robust;
mod rows;
pub mod schema;
mod selinv;
pub mod settings;
pub mod simulate;
mod snooping;
mod solver;
mod sparse;
pub mod types;
pub mod variance;

pub use adjust::adjust;
pub use input::NetworkInput;
pub use monte_carlo::{sampler, Sampler};
pub use problem::{problem, weights};
pub use quality::CHECKED_REDUNDANCY;
pub use result::{
    Adjustment, BarResult, Ellipsoid, GlobalTest, RejectedRow, RowKind, RowResult, StationResult,
};
pub use robust::{ROBUST_MIN_REDUNDANCY, ROBUST_SETTLED_SD};
pub use settings::{Datum, MonteCarlo, Robust, RobustKind, Settings, Weighting};
pub use types::*;
