//! Analysis of calibrated samples and tracks: gait events and parameters, posture, activity
//! intensity, fall detection, activity recognition, baseline change — one file per method.

pub mod baseline;
pub mod bouts;
pub mod gait_bouts;
pub mod gait_ic;
pub mod gait_signal;
pub mod gait_turns;
pub mod intensity;
pub mod nonwear;
pub mod posture;
pub mod sleep;

pub mod falls;
pub mod features;
pub mod har;
pub mod har_sequence;
mod har_upright;
mod har_windows;
pub mod model;
