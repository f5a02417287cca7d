//! Network adjustment of combined laser-tracker and total-station networks
//! ([LiQuLi2020]), rigorous and sparse. Conventions: [`crate::conventions`].

pub mod model;
pub mod types;

pub use types::*;
