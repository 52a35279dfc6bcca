//! Mahony's explicit complementary filter (IMU form, Mahony, Hamel & Pflimlin 2008): the
//! cross product of measured and predicted "up" drives a proportional correction of the rate
//! and an integral term that tracks the gyro bias. A classic baseline.

use serde::{Deserialize, Serialize};

use super::baseline;
use crate::error::{Error, Result};
use crate::quat::{self, Quat, Vec3};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Params {
    /// Proportional gain, 1/s.
    pub kp_per_s: f64,
    /// Integral (bias) gain, 1/s².
    pub ki_per_s2: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            kp_per_s: 1.0,
            ki_per_s2: 0.05,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct State {
    pub quat: Quat,
    /// Integral term; the gyro bias estimate is its negative.
    pub integral_rad_s: Vec3,
    pub initialised: bool,
    pub last_time_s: Option<f64>,
}

impl Default for State {
    fn default() -> Self {
        State {
            quat: quat::IDENTITY,
            integral_rad_s: [0.0; 3],
            initialised: false,
            last_time_s: None,
        }
    }
}

#[derive(Debug, Clone)]
pub struct MahonyFilter {
    params: Params,
    state: State,
}

impl MahonyFilter {
    pub fn new(params: Params) -> Result<Self> {
        if !(params.kp_per_s >= 0.0) || !(params.ki_per_s2 >= 0.0) {
            return Err(Error::value(format!(
                "Mahony gains must be >= 0; got {params:?}"
            )));
        }
        Ok(MahonyFilter {
            params,
            state: State::default(),
        })
    }
    pub fn params(&self) -> &Params {
        &self.params
    }
    pub fn state(&self) -> &State {
        &self.state
    }
    pub fn set_state(&mut self, state: State) -> Result<()> {
        if (quat::norm(&state.quat) - 1.0).abs() > 1e-6
            || !state.integral_rad_s.iter().all(|v| v.is_finite())
        {
            return Err(Error::state(
                "Mahony state has a non-unit quaternion or non-finite bias",
            ));
        }
        self.state = state;
        Ok(())
    }
    pub fn quat(&self) -> Quat {
        self.state.quat
    }
    pub fn gyr_bias_rad_s(&self) -> Vec3 {
        quat::vscale(&self.state.integral_rad_s, -1.0)
    }

    #[inline]
    fn step(&mut self, dt: f64, gyr: &Vec3, acc: &Vec3) {
        let s = &mut self.state;
        if baseline::level_on_first(&mut s.initialised, &mut s.quat, acc) {
            return;
        }
        if dt <= 0.0 {
            return;
        }
        let mut w = *gyr;
        let an = quat::vnorm(acc);
        if an > 0.0 {
            let a = quat::vscale(acc, 1.0 / an);
            let up = quat::rotate_inv(&s.quat, &[0.0, 0.0, 1.0]);
            let e = quat::cross(&a, &up);
            for i in 0..3 {
                s.integral_rad_s[i] += self.params.ki_per_s2 * e[i] * dt;
                w[i] += self.params.kp_per_s * e[i] + s.integral_rad_s[i];
            }
        }
        let th = quat::vscale(&w, dt);
        s.quat = quat::normalize(&quat::mul(&s.quat, &quat::from_rotvec(&th)));
    }
}

baseline::baseline_filter!(MahonyFilter, |f: &MahonyFilter| f.gyr_bias_rad_s());
