//! metronet's files: JSON documents read into columns ([`json_read`]),
//! result tables ([`metronet_core::table::Table`]) written as JSON text
//! ([`json`]) and as Excel workbooks ([`xlsx`], by rust_xlsxwriter, the
//! layout decided by the caller); STEP text's reals and repeated blocks
//! ([`step`]). No mathematics here, and no pyo3: the
//! binding hands over the bytes, the tables and the layout.

pub mod json;
pub mod json_read;
pub mod step;
pub mod xlsx;
