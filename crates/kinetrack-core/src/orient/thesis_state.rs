//! Running state and per-sample outputs of the thesis filter.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::quat::{self, Quat, Vec3};
use crate::rest::RestState;

/// Everything the filter carries from one sample to the next; saving and restoring it resumes
/// the filter exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct State {
    /// Sensor→earth orientation [w, x, y, z].
    pub quat: Quat,
    pub gyr_bias_rad_s: Vec3,
    /// Low-passed specific force, m/s².
    pub acc_lpf_m_s2: Vec3,
    /// Previous raw specific force, m/s² (published stillness test; zero before the first sample,
    /// as `g_old = 0` in `capture.m`).
    pub acc_prev_m_s2: Vec3,
    pub vel_m_s: Vec3,
    pub pos_m: Vec3,
    pub rest: RestState,
    /// Time of the previous sample, s; `None` before the first.
    pub time_prev_s: Option<f64>,
    /// Samples seen so far.
    pub samples: u64,
    /// Start-up sums (sample count is `samples` while `samples < startup_samples`).
    pub startup_gyr_sum_rad_s: Vec3,
    pub startup_acc_sum_m_s2: Vec3,
    /// |a| at rest the fixed variant treats as 1 g, m/s² (start-up mean, else gravity).
    pub acc_norm_ref_m_s2: f64,
    /// Rest time the fixed variant's bias estimate is based on, s (caps at the bias time
    /// constant; below it the estimate is the plain mean of the rest samples).
    pub bias_rest_s: f64,
}

impl State {
    pub fn validate(&self) -> Result<()> {
        let vecs: [(&str, &[f64]); 7] = [
            ("quat", &self.quat),
            ("gyr_bias_rad_s", &self.gyr_bias_rad_s),
            ("acc_lpf_m_s2", &self.acc_lpf_m_s2),
            ("acc_prev_m_s2", &self.acc_prev_m_s2),
            ("vel_m_s", &self.vel_m_s),
            ("pos_m", &self.pos_m),
            (
                "startup sums",
                &[
                    self.startup_gyr_sum_rad_s[0],
                    self.startup_gyr_sum_rad_s[1],
                    self.startup_gyr_sum_rad_s[2],
                    self.startup_acc_sum_m_s2[0],
                    self.startup_acc_sum_m_s2[1],
                    self.startup_acc_sum_m_s2[2],
                ],
            ),
        ];
        for (name, v) in vecs {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(Error::state(format!("state {name} is not finite: {v:?}")));
            }
        }
        let n = quat::norm(&self.quat);
        if (n - 1.0).abs() > 1e-6 {
            return Err(Error::state(format!(
                "state quat must have unit norm; got norm {n}"
            )));
        }
        if !(self.acc_norm_ref_m_s2.is_finite() && self.acc_norm_ref_m_s2 > 0.0) {
            return Err(Error::state(format!(
                "state acc_norm_ref_m_s2 must be positive; got {}",
                self.acc_norm_ref_m_s2
            )));
        }
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        if !(non_negative(self.bias_rest_s) && non_negative(self.rest.still_s)) {
            return Err(Error::state(
                "state rest times must be finite and non-negative",
            ));
        }
        if let Some(t) = self.time_prev_s {
            if !t.is_finite() {
                return Err(Error::state("state time_prev_s is not finite"));
            }
        }
        Ok(())
    }
}

/// One sample's estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Output {
    pub quat: Quat,
    pub gyr_bias_rad_s: Vec3,
    pub rest: bool,
    pub vel_m_s: Vec3,
    pub pos_m: Vec3,
    pub acc_earth_free_m_s2: Vec3,
}

/// A batch of outputs, one row per sample (columns kept apart for zero-copy hand-off).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outputs {
    pub quat: Vec<Quat>,
    pub gyr_bias_rad_s: Vec<Vec3>,
    pub rest: Vec<bool>,
    pub vel_m_s: Vec<Vec3>,
    pub pos_m: Vec<Vec3>,
    pub acc_earth_free_m_s2: Vec<Vec3>,
}

impl Outputs {
    pub fn with_capacity(n: usize) -> Outputs {
        Outputs {
            quat: Vec::with_capacity(n),
            gyr_bias_rad_s: Vec::with_capacity(n),
            rest: Vec::with_capacity(n),
            vel_m_s: Vec::with_capacity(n),
            pos_m: Vec::with_capacity(n),
            acc_earth_free_m_s2: Vec::with_capacity(n),
        }
    }

    #[inline]
    pub fn push(&mut self, o: &Output) {
        self.quat.push(o.quat);
        self.gyr_bias_rad_s.push(o.gyr_bias_rad_s);
        self.rest.push(o.rest);
        self.vel_m_s.push(o.vel_m_s);
        self.pos_m.push(o.pos_m);
        self.acc_earth_free_m_s2.push(o.acc_earth_free_m_s2);
    }

    pub fn len(&self) -> usize {
        self.quat.len()
    }

    pub fn is_empty(&self) -> bool {
        self.quat.is_empty()
    }
}
