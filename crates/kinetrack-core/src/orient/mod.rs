//! Orientation filters, one file each.

pub mod thesis;
pub mod thesis_params;
pub mod thesis_state;
