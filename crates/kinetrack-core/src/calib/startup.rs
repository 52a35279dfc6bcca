//! Start-up statistics: mean gyro (its bias) and mean accelerometer ("down") over the first
//! seconds of a recording, and a rest test saying whether those means can be trusted.
//! The thesis averaged its first 1000 packets for the same purpose (C.3) without testing rest.

use crate::error::{Error, Result};
use crate::{quat, GRAVITY_M_S2};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartupParams {
    pub window_s: f64,
    /// Rest test limits: per-axis standard deviation (largest axis) and |mean acc| − g0.
    pub gyr_std_max_rad_s: f64,
    pub acc_std_max_m_s2: f64,
    pub acc_norm_tol_m_s2: f64,
}

impl Default for StartupParams {
    fn default() -> Self {
        // Noise at rest of the thesis parts at ~30 Hz: ≈ 0.004 rad/s (ADXRS150), ≈ 0.01 m/s²
        // (ADXL203 plus quantisation); the limits are several times that, far below hand motion.
        // |a| tolerance ≈ 5 %: an uncalibrated scale may be off by a few per cent.
        StartupParams {
            window_s: 5.0,
            gyr_std_max_rad_s: 0.02,
            acc_std_max_m_s2: 0.1,
            acc_norm_tol_m_s2: 0.5,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct StartupStats {
    pub n: usize,
    pub window_s: f64,
    pub gyr_mean_rad_s: [f64; 3],
    pub gyr_std_rad_s: [f64; 3],
    pub acc_mean_m_s2: [f64; 3],
    pub acc_std_m_s2: [f64; 3],
    pub acc_norm_m_s2: f64,
    /// Unit vector of gravity in the sensor frame (opposite to the mean specific force).
    pub down: [f64; 3],
    /// Initial orientation sensor → ENU from the mean specific force, heading zero.
    pub quat: [f64; 4],
    pub at_rest: bool,
    /// Why the window is not at rest (empty when it is).
    pub reasons: Vec<String>,
}

pub fn startup(
    time_s: &[f64],
    gyr_rad_s: &[[f64; 3]],
    acc_m_s2: &[[f64; 3]],
    p: &StartupParams,
) -> Result<StartupStats> {
    super::check_rest_input(
        time_s,
        gyr_rad_s,
        acc_m_s2,
        &[
            ("window_s", p.window_s),
            ("gyr_std_max_rad_s", p.gyr_std_max_rad_s),
            ("acc_std_max_m_s2", p.acc_std_max_m_s2),
            ("acc_norm_tol_m_s2", p.acc_norm_tol_m_s2),
        ],
    )?;
    if time_s.is_empty() {
        return Err(Error::shape("no samples for the start-up window"));
    }
    let t0 = time_s[0];
    let span = time_s[time_s.len() - 1] - t0;
    // Half a typical sample step of slack so a window of exactly the recording's length fits.
    let slack = if time_s.len() > 1 {
        span / (time_s.len() - 1) as f64
    } else {
        0.0
    };
    if span + slack < p.window_s {
        return Err(Error::value(format!(
            "the recording covers {span:.2} s; the start-up window needs {:.2} s",
            p.window_s
        )));
    }
    let n = time_s.iter().take_while(|&&t| t - t0 < p.window_s).count();
    if n < 10 {
        return Err(Error::value(format!(
            "only {n} samples in the {:.2} s start-up window; need at least 10",
            p.window_s
        )));
    }
    let (gm, gs) = super::mean_std3(&gyr_rad_s[..n]);
    let (am, as_) = super::mean_std3(&acc_m_s2[..n]);
    let norm = quat::vnorm(&am);
    let mut reasons = Vec::new();
    let gmax = super::max3(&gs);
    if gmax > p.gyr_std_max_rad_s {
        reasons.push(format!(
            "gyro std {gmax:.4} rad/s exceeds {} rad/s (the sensor turned)",
            p.gyr_std_max_rad_s
        ));
    }
    let amax = super::max3(&as_);
    if amax > p.acc_std_max_m_s2 {
        reasons.push(format!(
            "accelerometer std {amax:.4} m/s² exceeds {} m/s² (the sensor moved)",
            p.acc_std_max_m_s2
        ));
    }
    if (norm - GRAVITY_M_S2).abs() > p.acc_norm_tol_m_s2 {
        reasons.push(format!(
            "mean |a| = {norm:.3} m/s² is not within {} m/s² of g = {GRAVITY_M_S2} m/s² (moving, or the accelerometer is not calibrated)",
            p.acc_norm_tol_m_s2
        ));
    }
    let down = if norm > 0.0 {
        quat::vscale(&am, -1.0 / norm)
    } else {
        [0.0, 0.0, -1.0]
    };
    Ok(StartupStats {
        n,
        window_s: time_s[n - 1] - t0,
        gyr_mean_rad_s: gm,
        gyr_std_rad_s: gs,
        acc_mean_m_s2: am,
        acc_std_m_s2: as_,
        acc_norm_m_s2: norm,
        down,
        quat: quat::from_gravity(&am),
        at_rest: reasons.is_empty(),
        reasons,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn still_window_gives_its_means_and_motion_is_detected() {
        let t: Vec<f64> = (0..600).map(|k| k as f64 / 30.0).collect();
        let gyr: Vec<[f64; 3]> = t
            .iter()
            .map(|x| [0.01, -0.02 + 1e-3 * (7.0 * x).sin(), 0.005])
            .collect();
        let acc: Vec<[f64; 3]> = t.iter().map(|_| [0.0, 0.0, 9.80665]).collect();
        let s = startup(&t, &gyr, &acc, &StartupParams::default()).unwrap();
        assert!(s.at_rest, "{:?}", s.reasons);
        assert_eq!(s.n, 150);
        assert!((s.gyr_mean_rad_s[0] - 0.01).abs() < 1e-12);
        assert_eq!(s.down, [0.0, 0.0, -1.0]);
        let turning: Vec<[f64; 3]> = t
            .iter()
            .map(|x| [0.0, 0.0, 0.5 * (2.0 * x).sin()])
            .collect();
        let s = startup(&t, &turning, &acc, &StartupParams::default()).unwrap();
        assert!(!s.at_rest && s.reasons[0].contains("gyro std"));
        let short = StartupParams {
            window_s: 60.0,
            ..Default::default()
        };
        assert!(startup(&t, &gyr, &acc, &short)
            .unwrap_err()
            .message
            .contains("covers"));
    }
}
