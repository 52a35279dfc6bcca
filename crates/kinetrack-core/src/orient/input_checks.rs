//! Input checks shared by the batch entry points of the orientation filters: shapes, finite
//! values, increasing time, units that look like deg/s or g.

use crate::error::{check, Error, Result};
use crate::quat::Vec3;

/// Checks one batch call; `time_s` may be empty when per-sample steps are passed instead.
/// One fused pass finds whether anything is wrong (the checks' separate passes were a third
/// of a filter's batch time); only then do the shared `check` helpers name the problem.
pub fn batch(time_s: &[f64], gyr_rad_s: &[Vec3], acc_m_s2: &[Vec3]) -> Result<()> {
    check::same_len("gyr_rad_s", gyr_rad_s.len(), "acc_m_s2", acc_m_s2.len())?;
    check::same_len("time_s", time_s.len(), "gyr_rad_s", gyr_rad_s.len())?;
    const GYR_LIMIT_RAD_S: f64 = 60.0; // as check::gyro_units_rad_s
    let mut ok = true;
    let mut t_prev = f64::NEG_INFINITY;
    for k in 0..time_s.len() {
        let (g, a, t) = (&gyr_rad_s[k], &acc_m_s2[k], time_s[k]);
        let good = g[0].abs() <= GYR_LIMIT_RAD_S
            && g[1].abs() <= GYR_LIMIT_RAD_S
            && g[2].abs() <= GYR_LIMIT_RAD_S
            && (a[0] + a[1] + a[2]).is_finite()
            && t.is_finite()
            && t > t_prev;
        ok &= good;
        t_prev = t;
    }
    if !ok {
        check::finite3("gyr_rad_s", gyr_rad_s)?;
        check::finite3("acc_m_s2", acc_m_s2)?;
        check::increasing_time(time_s)?;
        check::gyro_units_rad_s("gyr_rad_s", gyr_rad_s)?;
        // Unreachable in practice: e.g. +inf and −inf summing to NaN is caught by finite3.
        return Err(Error::value(
            "gyr_rad_s, acc_m_s2 or time_s has an invalid value",
        ));
    }
    acc_units_m_s2(acc_m_s2)
}

/// Specific force in g instead of m/s² has a typical norm near 1; a recording in m/s² has a
/// median norm near 9.8 (gravity is always there). Judged on the median so motion does not
/// trigger it.
pub fn acc_units_m_s2(acc_m_s2: &[Vec3]) -> Result<()> {
    if acc_m_s2.is_empty() {
        return Ok(());
    }
    let step = (acc_m_s2.len() / 1001).max(1);
    let mut norms: Vec<f64> = acc_m_s2
        .iter()
        .step_by(step)
        .map(|a| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt())
        .collect();
    norms.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    let median = norms[norms.len() / 2];
    if median < 3.0 {
        return Err(Error::value(format!(
            "acc_m_s2 has a median norm of {median:.3}: that looks like g, not m/s²; multiply by 9.80665"
        )));
    }
    Ok(())
}

/// Per-sample step for a single update.
pub fn step(dt_s: f64, gyr_rad_s: &Vec3, acc_m_s2: &Vec3) -> Result<()> {
    if !(dt_s >= 0.0) || !dt_s.is_finite() {
        return Err(Error::time(format!(
            "time step must be finite and >= 0 s; got {dt_s}"
        )));
    }
    if !gyr_rad_s
        .iter()
        .chain(acc_m_s2.iter())
        .all(|v| v.is_finite())
    {
        return Err(Error::value(format!(
            "sample is not finite: gyr {gyr_rad_s:?}, acc {acc_m_s2:?}"
        )));
    }
    Ok(())
}
