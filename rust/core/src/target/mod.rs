//! The laser target ([Yang2015]): attitude from inclinometer, camera and
//! instrument; the camera's calibration; uncertainty.

pub mod calibration;
pub mod offset;
pub mod pose;
pub mod spot;
