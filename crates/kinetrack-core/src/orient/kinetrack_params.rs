//! Parameters of kinetrack's causal filter (`kinetrack_filter`) and the coefficients derived
//! from them once (checked: a bad parameter is an error naming it).

use serde::{Deserialize, Serialize};

use super::rest_detector::RestParams;
use crate::error::{Error, Result};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Params {
    /// Gyroscope white-noise density, rad/s/√Hz (angle random walk).
    pub gyr_noise_rad_s_sqrt_hz: f64,
    /// Gyro-bias random walk, rad/s/√s.
    pub bias_walk_rad_s_sqrt_s: f64,
    /// Relative gyro scale-factor / misalignment uncertainty: orientation error grows with the
    /// angle turned, not only with time (dimensionless, e.g. 0.005 = 0.5 %).
    pub gyr_scale_error: f64,
    /// Prior standard deviation of the gyro bias at start, rad/s.
    pub bias_init_rad_s: f64,
    /// Prior standard deviation of the tilt at start (after levelling on the first sample), rad.
    pub tilt_init_rad: f64,
    /// Accelerometer noise density as it enters the velocity (sensor noise and vibration), m/s²/√Hz.
    pub acc_noise_m_s2_sqrt_hz: f64,
    /// How far the velocity of the sensor typically strays from zero, m/s.
    pub velocity_bound_m_s: f64,
    /// Correlation time of that velocity, s: the pseudo-measurement's information rate is
    /// one velocity_bound² per correlation time.
    pub velocity_time_s: f64,
    /// Prior standard deviation of the lever arm from the centre the sensor turns about to the
    /// sensor, m (0: no lever arm). The velocity that stays bounded is then the pivot's,
    /// `v − R (ω × r)`: the part of the sensor's velocity caused by turning about a joint or a
    /// hand is explained instead of being mistaken for tilt.
    pub lever_arm_init_m: f64,
    /// Random walk of the lever arm, m/√s (the pivot changes between movements).
    pub lever_arm_walk_m_sqrt_s: f64,
    /// Leak time constant of the velocity state, s (0: no leak). With a leak the state is a
    /// high-passed velocity, so a sustained walk at constant speed is not read as tilt.
    pub velocity_leak_s: f64,
    /// Velocity noise at detected rest (zero-velocity update), m/s.
    pub rest_velocity_m_s: f64,
    /// Gyro noise used for the zero-rate measurement at rest, rad/s/√Hz.
    pub rest_gyr_noise_rad_s_sqrt_hz: f64,
    /// Kalman update period, s (the strapdown runs every sample).
    pub kf_period_s: f64,
    /// Accelerometer measurement range (per axis), m/s²; samples at the limit are saturated
    /// (`f64::MAX`: no limit; a finite number so the parameters stay JSON).
    pub acc_range_m_s2: f64,
    /// Gyroscope measurement range (per axis), rad/s.
    pub gyr_range_rad_s: f64,
    /// Delay of the inertial data behind the motion (sensor filter group delay, bus latency),
    /// s. The output quaternion is advanced by the current rate over this delay; the internal
    /// state is not. 0 for a device whose latency is unknown.
    pub latency_s: f64,
    /// A step longer than this (lost frames, a disconnect) is a gap, s: the rotation during it
    /// is unknown, so instead of integrating one gyro sample across it the filter restarts its
    /// tilt from the accelerometer (heading and gyro bias kept). 0 disables.
    pub max_gap_s: f64,
    pub rest: RestParams,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            gyr_noise_rad_s_sqrt_hz: 0.003,
            bias_walk_rad_s_sqrt_s: 5e-4,
            gyr_scale_error: 0.01,
            bias_init_rad_s: 1.0_f64.to_radians(),
            tilt_init_rad: 5.0_f64.to_radians(),
            acc_noise_m_s2_sqrt_hz: 0.05,
            velocity_bound_m_s: 0.5,
            velocity_time_s: 1.0,
            velocity_leak_s: 0.0,
            lever_arm_init_m: 0.2,
            lever_arm_walk_m_sqrt_s: 0.01,
            rest_velocity_m_s: 0.02,
            rest_gyr_noise_rad_s_sqrt_hz: 0.003,
            kf_period_s: 0.1,
            acc_range_m_s2: f64::MAX,
            gyr_range_rad_s: f64::MAX,
            latency_s: 0.0,
            max_gap_s: 1.0,
            rest: RestParams::default(),
        }
    }
}

/// Values derived from the parameters once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    pub q_gyr: f64,
    pub q_bias: f64,
    pub q_acc: f64,
    /// Velocity pseudo-measurement variance times block length: r = r_v_times_t / T.
    pub r_v_times_t: f64,
    pub r_rest_v: f64,
    pub r_rest_gyr_times_t: f64,
}

impl Coefficients {
    pub fn new(p: &Params) -> Result<Self> {
        let positive = [
            ("gyr_noise_rad_s_sqrt_hz", p.gyr_noise_rad_s_sqrt_hz),
            ("bias_init_rad_s", p.bias_init_rad_s),
            ("tilt_init_rad", p.tilt_init_rad),
            ("acc_noise_m_s2_sqrt_hz", p.acc_noise_m_s2_sqrt_hz),
            ("velocity_bound_m_s", p.velocity_bound_m_s),
            ("velocity_time_s", p.velocity_time_s),
            ("rest_velocity_m_s", p.rest_velocity_m_s),
            (
                "rest_gyr_noise_rad_s_sqrt_hz",
                p.rest_gyr_noise_rad_s_sqrt_hz,
            ),
            ("kf_period_s", p.kf_period_s),
            ("acc_range_m_s2", p.acc_range_m_s2),
            ("gyr_range_rad_s", p.gyr_range_rad_s),
            ("rest.lowpass_s", p.rest.lowpass_s),
            ("rest.gyr_threshold_rad_s", p.rest.gyr_threshold_rad_s),
            ("rest.acc_threshold_m_s2", p.rest.acc_threshold_m_s2),
        ];
        for (name, v) in positive {
            if !(v > 0.0) || v.is_nan() {
                return Err(Error::value(format!(
                    "parameter {name} must be > 0; got {v}"
                )));
            }
        }
        if !(p.latency_s >= 0.0) || !p.latency_s.is_finite() {
            return Err(Error::value(format!(
                "parameter latency_s must be finite and >= 0; got {}",
                p.latency_s
            )));
        }
        if !(p.max_gap_s >= 0.0) || !p.max_gap_s.is_finite() {
            return Err(Error::value(format!(
                "parameter max_gap_s must be finite and >= 0; got {}",
                p.max_gap_s
            )));
        }
        if !(p.lever_arm_init_m >= 0.0) || !(p.lever_arm_walk_m_sqrt_s >= 0.0) {
            return Err(Error::value(
                "lever_arm_init_m and lever_arm_walk_m_sqrt_s must be >= 0",
            ));
        }
        if !(p.velocity_leak_s >= 0.0) {
            return Err(Error::value(format!(
                "velocity_leak_s must be >= 0; got {}",
                p.velocity_leak_s
            )));
        }
        if !(p.bias_walk_rad_s_sqrt_s >= 0.0)
            || !(p.gyr_scale_error >= 0.0)
            || !(p.rest.min_duration_s >= 0.0)
        {
            return Err(Error::value(
                "bias_walk_rad_s_sqrt_s and rest.min_duration_s must be >= 0",
            ));
        }
        Ok(Coefficients {
            q_gyr: p.gyr_noise_rad_s_sqrt_hz.powi(2),
            q_bias: p.bias_walk_rad_s_sqrt_s.powi(2),
            q_acc: p.acc_noise_m_s2_sqrt_hz.powi(2),
            r_v_times_t: p.velocity_bound_m_s.powi(2) * p.velocity_time_s,
            r_rest_v: p.rest_velocity_m_s.powi(2),
            r_rest_gyr_times_t: p.rest_gyr_noise_rad_s_sqrt_hz.powi(2),
        })
    }
}
