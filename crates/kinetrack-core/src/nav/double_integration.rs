//! The thesis's displacement: rotate specific force to earth, remove gravity, integrate twice.
//! Kept as the baseline every drift-compensated method is measured against (it diverges).

use crate::error::{check, Error, Result};
use crate::quat::{self, Quat, Vec3};
use crate::GRAVITY_M_S2;

/// Velocity and position (earth frame, start at rest at the origin) by trapezoidal integration of
/// `q ⊗ f ⊗ q* − g·ẑ` over the per-sample times.
pub fn integrate(
    time_s: &[f64],
    quat_: &[Quat],
    acc_m_s2: &[Vec3],
) -> Result<(Vec<Vec3>, Vec<Vec3>)> {
    check::same_len("time_s", time_s.len(), "quat", quat_.len())?;
    check::same_len("time_s", time_s.len(), "acc_m_s2", acc_m_s2.len())?;
    check::increasing_time(time_s)?;
    check::finite3("acc_m_s2", acc_m_s2)?;
    if let Some(i) = quat_
        .iter()
        .position(|q| (quat::norm(q) - 1.0).abs() >= 1e-3)
    {
        return Err(Error::value(format!(
            "quat row {i} is not a unit quaternion: {:?}",
            quat_[i]
        )));
    }
    let n = time_s.len();
    let mut vel = vec![[0.0; 3]; n];
    let mut pos = vec![[0.0; 3]; n];
    let free = |k: usize| {
        let mut a = quat::rotate(&quat_[k], &acc_m_s2[k]);
        a[2] -= GRAVITY_M_S2;
        a
    };
    let mut a_prev = if n > 0 { free(0) } else { [0.0; 3] };
    for k in 1..n {
        let dt = time_s[k] - time_s[k - 1];
        let a = free(k);
        for j in 0..3 {
            vel[k][j] = vel[k - 1][j] + 0.5 * (a[j] + a_prev[j]) * dt;
            pos[k][j] = pos[k - 1][j] + 0.5 * (vel[k][j] + vel[k - 1][j]) * dt;
        }
        a_prev = a;
    }
    Ok((vel, pos))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_acceleration_gives_the_closed_form_parabola() {
        let n = 101;
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
        let q = vec![quat::IDENTITY; n];
        let acc = vec![[0.5, 0.0, GRAVITY_M_S2]; n];
        let (v, p) = integrate(&t, &q, &acc).unwrap();
        assert!((v[n - 1][0] - 0.5).abs() < 1e-12);
        // Trapezoid on a linear velocity is exact: x = ½ a t².
        assert!((p[n - 1][0] - 0.25).abs() < 1e-12);
        assert!(p[n - 1][2].abs() < 1e-12);
    }
}
