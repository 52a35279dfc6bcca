//! Madgwick's gradient-descent filter (IMU form, Madgwick 2010): one normalised gradient step
//! of the "predicted up vs. measured up" error per sample, scaled by β. A classic baseline
//! without bias estimation.

use serde::{Deserialize, Serialize};

use super::input_checks;
use super::kinetrack_filter::Outputs;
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

    pub fn update(&mut self, dt_s: f64, gyr: &Vec3, acc: &Vec3) -> Result<()> {
        input_checks::step(dt_s, gyr, acc)?;
        self.step(dt_s, gyr, acc);
        Ok(())
    }

    #[inline]
    fn step(&mut self, dt: f64, gyr: &Vec3, acc: &Vec3) {
        let s = &mut self.state;
        if !s.initialised {
            if quat::vnorm(acc) > 0.0 {
                s.quat = quat::from_gravity(acc);
            }
            s.initialised = true;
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

    pub fn run(&mut self, time_s: &[f64], gyr: &[Vec3], acc: &[Vec3]) -> Result<Outputs> {
        input_checks::batch(time_s, gyr, acc)?;
        let mut out = Outputs::with_capacity(time_s.len());
        let mut tp = self.state.last_time_s;
        if let (Some(t_last), Some(t0)) = (tp, time_s.first()) {
            if !(*t0 > t_last) {
                return Err(Error::time(format!(
                    "time_s starts at {t0} s, not after {t_last} s"
                )));
            }
        }
        for k in 0..time_s.len() {
            let dt = tp.map_or(0.0, |t| time_s[k] - t);
            tp = Some(time_s[k]);
            self.step(dt, &gyr[k], &acc[k]);
            out.quat.push(self.state.quat);
            out.gyr_bias_rad_s.push([0.0; 3]);
            out.rest.push(false);
            out.inclination_std_rad.push(f64::NAN);
        }
        self.state.last_time_s = tp;
        Ok(out)
    }
}
