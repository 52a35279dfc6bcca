//! Orientation filters, one file each.

pub mod thesis;
