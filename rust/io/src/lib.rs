//! metronet's result tables ([`metronet_core::table::Table`]) to files:
//! JSON text ([`json`]) and Excel workbooks ([`xlsx`], by rust_xlsxwriter,
//! the layout decided by the caller). No mathematics here, and no pyo3: the
//! binding hands over the tables and the layout.

pub mod json;
pub mod xlsx;
