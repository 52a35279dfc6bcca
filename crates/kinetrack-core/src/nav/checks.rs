//! Input checks shared by the navigation entry points (shape, finiteness, time, units).

use crate::error::{check, Error, Result};
use crate::quat::Vec3;

/// Time, gyroscope (rad/s) and specific force (m/s²) of one trial, checked together.
pub fn imu(time_s: &[f64], gyr_rad_s: &[Vec3], acc_m_s2: &[Vec3]) -> Result<()> {
    check::same_len("time_s", time_s.len(), "gyr_rad_s", gyr_rad_s.len())?;
    check::same_len("time_s", time_s.len(), "acc_m_s2", acc_m_s2.len())?;
    if time_s.len() < 2 {
        return Err(Error::shape(format!(
            "navigation needs at least 2 samples; got {}",
            time_s.len()
        )));
    }
    check::increasing_time(time_s)?;
    check::finite3("gyr_rad_s", gyr_rad_s)?;
    check::finite3("acc_m_s2", acc_m_s2)?;
    check::gyro_units_rad_s("gyr_rad_s", gyr_rad_s)?;
    // Specific force in g instead of m/s² has a mean magnitude near 1, not near 9.81.
    let mean_norm: f64 =
        acc_m_s2.iter().map(crate::quat::vnorm).sum::<f64>() / acc_m_s2.len() as f64;
    if mean_norm < 3.0 {
        return Err(Error::value(format!(
            "acc_m_s2 has a mean magnitude of {mean_norm:.3}, which looks like g rather than m/s²; \
             multiply by 9.80665"
        )));
    }
    Ok(())
}

pub fn positive(name: &str, v: f64) -> Result<()> {
    if !(v > 0.0) || !v.is_finite() {
        return Err(Error::value(format!(
            "{name} must be a positive finite number; got {v}"
        )));
    }
    Ok(())
}
