//! Network adjustment of combined laser-tracker and total-station networks
//! ([LiQuLi2020]), rigorous and sparse. Conventions: [`crate::conventions`].

mod adjust;
mod defect;
mod initial;
pub mod model;
pub mod plan;
mod selinv;
pub mod simulate;
mod sparse;
pub mod types;

pub use adjust::{
    adjust, Adjustment, BarResult, Ellipsoid, Rejection, RowKind, RowResult, StationResult,
    Termination,
};
pub use types::*;
