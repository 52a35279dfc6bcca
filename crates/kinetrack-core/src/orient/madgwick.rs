//! Madgwick's gradient-descent filter (IMU form, Madgwick 2010): one normalised gradient step
//! of the "predicted up vs. measured up" error per sample, scaled by β. A classic baseline
//! without bias estimation.

use serde::{Deserialize, Serialize};

use super::baseline;
use crate::error::{Error, Result};
use crate::quat::{self, Quat, Vec3};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Params {
    /// Gradient step gain β, rad/s.
    pub beta_rad_s: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params { beta_rad_s: 0.041 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct State {
    pub quat: Quat,
    pub initialised: bool,
    pub last_time_s: Option<f64>,
}

impl Default for State {
    fn default() -> Self {
        State {
            quat: quat::IDENTITY,
            initialised: false,
            last_time_s: None,
        }
    }
}

#[derive(Debug, Clone)]
pub struct MadgwickFilter {
    params: Params,
    state: State,
}

impl MadgwickFilter {
    pub fn new(params: Params) -> Result<Self> {
        if !(params.beta_rad_s >= 0.0) {
            return Err(Error::value(format!(
                "Madgwick beta must be >= 0; got {}",
                params.beta_rad_s
            )));
        }
        Ok(MadgwickFilter {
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
        if (quat::norm(&state.quat) - 1.0).abs() > 1e-6 {
            return Err(Error::state("Madgwick state has a non-unit quaternion"));
        }
        self.state = state;
        Ok(())
    }
    pub fn quat(&self) -> Quat {
        self.state.quat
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
        let q = s.quat;
        // q̇ from the gyro: ½ q ⊗ (0, ω)
        let qw = quat::mul(&q, &[0.0, gyr[0], gyr[1], gyr[2]]);
        let mut qdot = [0.5 * qw[0], 0.5 * qw[1], 0.5 * qw[2], 0.5 * qw[3]];
        let an = quat::vnorm(acc);
        if an > 0.0 {
            let a = quat::vscale(acc, 1.0 / an);
            // f = R(q)ᵀ ẑ − a (predicted minus measured up, sensor frame); gradient = Jᵀ f.
            let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
            let f = [
                2.0 * (x * z - w * y) - a[0],
                2.0 * (w * x + y * z) - a[1],
                2.0 * (0.5 - x * x - y * y) - a[2],
            ];
            let g = [
                -2.0 * y * f[0] + 2.0 * x * f[1],
                2.0 * z * f[0] + 2.0 * w * f[1] - 4.0 * x * f[2],
                -2.0 * w * f[0] + 2.0 * z * f[1] - 4.0 * y * f[2],
                2.0 * x * f[0] + 2.0 * y * f[1],
            ];
            let gn = quat::norm(&g);
            if gn > 0.0 {
                for i in 0..4 {
                    qdot[i] -= self.params.beta_rad_s * g[i] / gn;
                }
            }
        }
        s.quat = quat::normalize(&[
            q[0] + qdot[0] * dt,
            q[1] + qdot[1] * dt,
            q[2] + qdot[2] * dt,
            q[3] + qdot[3] * dt,
        ]);
    }
}

baseline::baseline_filter!(MadgwickFilter, |_: &MadgwickFilter| [0.0; 3]);
