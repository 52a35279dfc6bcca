//! Rest detection for the kinetrack filter: a sensor is at rest when its bias-corrected,
//! low-passed angular rate and its accelerometer's deviation from its own low-pass stay below
//! thresholds for a minimum time. Low-passing the rate removes gyro noise so the threshold can
//! stay small; the accelerometer deviation catches translation, tapping and vibration.

use serde::{Deserialize, Serialize};

use crate::quat::Vec3;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RestParams {
    /// Low-pass time constant of the rate and accelerometer signals, s.
    pub lowpass_s: f64,
    /// Largest low-passed, bias-corrected rate norm at rest, rad/s.
    pub gyr_threshold_rad_s: f64,
    /// Largest accelerometer deviation from its low-pass at rest, m/s².
    pub acc_threshold_m_s2: f64,
    /// Time the thresholds must hold before rest is declared, s.
    pub min_duration_s: f64,
}

impl Default for RestParams {
    fn default() -> Self {
        RestParams {
            lowpass_s: 0.5,
            gyr_threshold_rad_s: 2.0_f64.to_radians(),
            acc_threshold_m_s2: 0.5,
            min_duration_s: 1.5,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct RestState {
    pub gyr_lp: Vec3,
    pub acc_lp: Vec3,
    pub still_s: f64,
    pub initialised: bool,
}

impl RestState {
    /// One sample; returns whether the sensor is at rest now.
    #[inline]
    pub fn update(&mut self, p: &RestParams, dt_s: f64, gyr_corrected: &Vec3, acc: &Vec3) -> bool {
        if !self.initialised {
            self.gyr_lp = *gyr_corrected;
            self.acc_lp = *acc;
            self.initialised = true;
            self.still_s = 0.0;
            return false;
        }
        let a = (dt_s * p.lowpass_s.recip()).min(1.0);
        let mut dg2 = 0.0;
        let mut da2 = 0.0;
        for i in 0..3 {
            self.gyr_lp[i] += a * (gyr_corrected[i] - self.gyr_lp[i]);
            self.acc_lp[i] += a * (acc[i] - self.acc_lp[i]);
            dg2 += self.gyr_lp[i] * self.gyr_lp[i];
            let d = acc[i] - self.acc_lp[i];
            da2 += d * d;
        }
        let still = dg2 < p.gyr_threshold_rad_s * p.gyr_threshold_rad_s
            && da2 < p.acc_threshold_m_s2 * p.acc_threshold_m_s2;
        if still {
            self.still_s += dt_s;
        } else {
            self.still_s = 0.0;
        }
        self.still_s >= p.min_duration_s
    }
}
