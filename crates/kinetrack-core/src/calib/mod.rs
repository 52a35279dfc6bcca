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

use crate::error::{check, Error, Result};

/// Input checks of the rest-finding steps (start-up window, static segments): matching
/// lengths, increasing time, finite values, a gyroscope in rad/s, and every limit positive.
pub(crate) fn check_rest_input(
    time_s: &[f64],
    gyr_rad_s: &[[f64; 3]],
    acc_m_s2: &[[f64; 3]],
    limits: &[(&str, f64)],
) -> Result<()> {
    check::same_len("time_s", time_s.len(), "gyr_rad_s", gyr_rad_s.len())?;
    check::same_len("time_s", time_s.len(), "acc_m_s2", acc_m_s2.len())?;
    check::increasing_time(time_s)?;
    check::finite3("gyr_rad_s", gyr_rad_s)?;
    check::finite3("acc_m_s2", acc_m_s2)?;
    check::gyro_units_rad_s("gyr_rad_s", gyr_rad_s)?;
    for &(name, v) in limits {
        if !(v > 0.0 && v.is_finite()) {
            return Err(Error::value(format!("{name} must be positive; got {v}")));
        }
    }
    Ok(())
}

/// Per-axis mean and (population) standard deviation of a stretch of rows, in two passes: the
/// statistics of a start-up window and of a static segment.
pub(crate) fn mean_std3(rows: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let n = rows.len() as f64;
    let mut m = [0.0; 3];
    let mut s = [0.0; 3];
    for i in 0..3 {
        m[i] = rows.iter().map(|r| r[i]).sum::<f64>() / n;
        s[i] = (rows.iter().map(|r| (r[i] - m[i]).powi(2)).sum::<f64>() / n).sqrt();
    }
    (m, s)
}

/// The largest of three values (a rest test's worst axis).
pub(crate) fn max3(v: &[f64; 3]) -> f64 {
    v[0].max(v[1]).max(v[2])
}
