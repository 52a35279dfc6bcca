//! Running state of kinetrack's causal filter (`kinetrack_filter`) as plain serde data, the
//! per-block record the smoother reads, and the filter's per-sample outputs.

use serde::{Deserialize, Serialize};

use super::kf_math::M9;
use super::rest_detector::RestState;
use crate::quat::{Quat, Vec3};

/// What one block accumulates between Kalman updates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Block {
    pub duration_s: f64,
    pub samples: u32,
    pub rest_samples: u32,
    /// ∫ earth-frame specific force dt (for the tilt→velocity Jacobian).
    pub force_int: Vec3,
    /// Σ raw gyro over rest samples (zero-rate measurement).
    pub gyr_rest_sum: Vec3,
    /// Orientation at the block start (for ∫R dt by the trapezoid rule).
    pub quat_start: Quat,
    /// Extra process variance from saturated samples.
    /// Unseen rotation of clipped gyro samples, rad (summed linearly: clipping errors of
    /// consecutive samples have the same sign).
    pub sat_gyr_rad: f64,
    pub sat_acc_var: f64,
    /// Angle turned in the block, rad (scale-factor error grows with it).
    pub angle_rad: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    pub quat: Quat,
    pub gyr_bias_rad_s: Vec3,
    pub velocity_m_s: Vec3,
    /// Lever arm from the pivot to the sensor, sensor frame, m.
    pub lever_arm_m: Vec3,
    pub cov: M9,
    pub block: Block,
    pub rest: RestState,
    pub at_rest: bool,
    pub initialised: bool,
    /// Time of the last sample seen by `run` (so a resumed batch knows its first step).
    pub last_time_s: Option<f64>,
    /// Latest bias-corrected rate (for the latency advance of the output).
    pub rate_rad_s: Vec3,
    /// √(P_xx + P_yy) after the latest Kalman step, rad.
    pub inclination_std_rad: f64,
}

/// One Kalman step as the smoother needs it: predicted and filtered nominal state and
/// covariance, and the block's transition matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct StepRecord {
    /// Index of the last sample of the block.
    pub sample: usize,
    pub phi: M9,
    pub quat_pred: Quat,
    pub bias_pred: Vec3,
    pub vel_pred: Vec3,
    pub lever_pred: Vec3,
    pub cov_pred: M9,
    pub quat_filt: Quat,
    pub bias_filt: Vec3,
    pub vel_filt: Vec3,
    pub lever_filt: Vec3,
    pub cov_filt: M9,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Outputs {
    pub quat: Vec<Quat>,
    pub gyr_bias_rad_s: Vec<Vec3>,
    pub rest: Vec<bool>,
    pub inclination_std_rad: Vec<f64>,
}

impl Outputs {
    pub fn with_capacity(n: usize) -> Self {
        Outputs {
            quat: Vec::with_capacity(n),
            gyr_bias_rad_s: Vec::with_capacity(n),
            rest: Vec::with_capacity(n),
            inclination_std_rad: Vec::with_capacity(n),
        }
    }
}
