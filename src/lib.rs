//! gestus
pub mod bml;
