//! Calibration: applying a device profile (counts → SI) and fitting one from data.
//!
//! - [`profile`]: the device profile (channel map, ADC, sensitivities, offsets, misalignment,
//!   temperature model, ranges), parsed from JSON with errors that name the field.
//! - [`apply`]: counts (N, 9) → acceleration, angular rate, temperature, clipping flags.
//! - [`six_position`]: accelerometer offset/scale/misalignment from static poses.
//! - [`temperature`]: gyro bias as a polynomial of temperature, from rest data.
//! - [`startup`]: mean gyro/acc over a start window and a rest test (bias and "down").
//! - [`segments`]: static segments of a continuous recording (poses for the six-position fit).

pub mod apply;
mod linalg;
pub mod profile;
mod profile_json;
pub mod segments;
pub mod six_position;
pub mod startup;
pub mod temperature;
pub mod wire_layout;

pub use apply::{apply, Calibrated};
pub use profile::Profile;
