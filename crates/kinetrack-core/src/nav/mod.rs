//! Navigation: strapdown integration, zero-velocity detection and updates, step-and-heading
//! dead reckoning, smoothing — one file per method.

pub mod checks;
pub mod double_integration;
pub mod heading_drift;
pub mod pdr;
pub mod rts;
pub mod stride_integration;
pub mod zupt_detector;
pub mod zupt_eskf;
