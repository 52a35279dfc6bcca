//! Orientation filters, one file each.

mod baseline;
pub mod input_checks;
pub mod kf_math;
pub mod kinetrack_filter;
pub mod kinetrack_params;
pub mod kinetrack_state;
pub mod madgwick;
pub mod mahony;
pub mod metrics;
pub mod rest_detector;
pub mod smoother;
pub mod thesis;
pub mod thesis_params;
pub mod thesis_state;
