//! Parameters of the thesis filter and the coefficients derived from them.
//!
//! The thesis gives its constants per packet at ≈ 30 packets/s. The published variant uses them
//! per sample exactly as `process_data.m` does; the fixed variant reads them as "per sample at
//! `reference_rate_hz`" and turns them into time constants, so behaviour does not change with
//! the sample rate.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::quat::{self, Quat, Vec3};
use crate::rest::RestParams;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Variant {
    /// `process_data.m` as printed, faults included.
    Published,
    /// The same filter with the faults corrected (see `docs/thesis-filter.md`).
    Fixed,
}

impl Variant {
    pub fn parse(name: &str) -> Result<Variant> {
        match name {
            "published" => Ok(Variant::Published),
            "fixed" => Ok(Variant::Fixed),
            other => Err(Error::value(format!(
                "unknown thesis filter variant {other:?}; use \"published\" or \"fixed\""
            ))),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    pub variant: Variant,
    /// Gyro-bias IIR pole per sample (thesis 0.9995). 1 freezes the bias.
    pub k_bias: f64,
    /// Accelerometer low-pass pole per sample (thesis 0.7).
    pub k_accel: f64,
    /// Still samples needed before rest (thesis τ_rest = 30).
    pub tau_rest: u64,
    /// Fixed variant: the rate at which the per-sample constants above hold, Hz.
    pub reference_rate_hz: f64,
    /// Rest window on the smoothed |a|, in g (published) or in units of the reference norm (fixed).
    pub rest_norm_min: f64,
    pub rest_norm_max: f64,
    /// Stillness bound, in g: published = change of the raw vector between samples; fixed =
    /// deviation of the raw vector from the smoothed one.
    pub still_acc_g: f64,
    /// Fixed variant: bias-corrected gyro magnitude below which a sample can be still, rad/s.
    /// `None`: no gyro test (the thesis).
    pub still_gyr_rad_s: Option<f64>,
    /// Samples averaged at start-up (assumed at rest) for gyro bias and accelerometer (thesis 1000).
    pub startup_samples: u64,
    /// Initial gyro bias when there is no start-up averaging, rad/s.
    pub initial_gyr_bias_rad_s: Option<Vec3>,
    /// Initial orientation [w,x,y,z]; `None`: identity (published) or from gravity (fixed).
    pub initial_quat: Option<Quat>,
    /// m/s² per g: the unit conversion, and the gravity subtracted in the velocity update.
    pub gravity_m_s2: f64,
}

impl Params {
    pub fn published() -> Params {
        Params {
            variant: Variant::Published,
            k_bias: 0.9995,
            k_accel: 0.7,
            tau_rest: 30,
            reference_rate_hz: 30.0,
            rest_norm_min: 0.98,
            rest_norm_max: 1.01,
            still_acc_g: 0.01,
            still_gyr_rad_s: None,
            startup_samples: 1000,
            initial_gyr_bias_rad_s: None,
            initial_quat: None,
            // process_data.m multiplies by 9.81.
            gravity_m_s2: 9.81,
        }
    }

    pub fn fixed() -> Params {
        Params {
            variant: Variant::Fixed,
            // A symmetric window: tolerates a ±2 % magnitude error (the thesis window is
            // narrower than a 1 % scale error on its upper side).
            rest_norm_min: 0.98,
            rest_norm_max: 1.02,
            // Noise of the raw-minus-smoothed vector stays well below this at any rate;
            // motion of the trunk exceeds it.
            still_acc_g: 0.03,
            // ≈ 8.6 °/s: standing sway stays below, turning and walking do not.
            still_gyr_rad_s: Some(0.15),
            // The fixed variant does not assume a still start; it learns the bias at the first rest.
            startup_samples: 0,
            gravity_m_s2: crate::GRAVITY_M_S2,
            ..Params::published()
        }
    }

    pub fn for_variant(variant: Variant) -> Params {
        match variant {
            Variant::Published => Params::published(),
            Variant::Fixed => Params::fixed(),
        }
    }

    pub fn validate(&self) -> Result<()> {
        let unit = |name: &str, v: f64, lo_open: bool| -> Result<()> {
            let ok = v.is_finite() && v <= 1.0 && if lo_open { v > 0.0 } else { v >= 0.0 };
            if ok {
                Ok(())
            } else {
                Err(Error::value(format!("{name} must be in (0, 1]; got {v}")))
            }
        };
        unit("k_bias", self.k_bias, true)?;
        unit("k_accel", self.k_accel, false)?;
        if self.k_accel >= 1.0 {
            return Err(Error::value(format!(
                "k_accel must be below 1 (1 would never see the accelerometer); got {}",
                self.k_accel
            )));
        }
        let positive = |name: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::value(format!(
                    "{name} must be a positive number; got {v}"
                )))
            }
        };
        positive("reference_rate_hz", self.reference_rate_hz)?;
        positive("gravity_m_s2", self.gravity_m_s2)?;
        positive("still_acc_g", self.still_acc_g)?;
        if let Some(g) = self.still_gyr_rad_s {
            positive("still_gyr_rad_s", g)?;
        }
        if !(self.rest_norm_min.is_finite()
            && self.rest_norm_max.is_finite()
            && 0.0 <= self.rest_norm_min
            && self.rest_norm_min < self.rest_norm_max)
        {
            return Err(Error::value(format!(
                "rest window must satisfy 0 <= rest_norm_min < rest_norm_max; got {} and {}",
                self.rest_norm_min, self.rest_norm_max
            )));
        }
        if let Some(b) = self.initial_gyr_bias_rad_s {
            if !b.iter().all(|v| v.is_finite()) {
                return Err(Error::value(format!(
                    "initial_gyr_bias_rad_s is not finite: {b:?}"
                )));
            }
            crate::error::check::gyro_units_rad_s("initial_gyr_bias_rad_s", &[b])?;
        }
        if let Some(q) = self.initial_quat {
            let n = quat::norm(&q);
            if !q.iter().all(|v| v.is_finite()) || (n - 1.0).abs() > 1e-6 {
                return Err(Error::value(format!(
                    "initial_quat must be a unit quaternion [w, x, y, z]; got {q:?} (norm {n})"
                )));
            }
        }
        Ok(())
    }
}

impl Default for Params {
    fn default() -> Params {
        Params::fixed()
    }
}

/// Values computed once from the parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    pub rest: RestParams,
    /// ln of the poles per second (fixed variant: k(Δt) = exp(Δt · ln_k_per_s)).
    pub ln_k_bias_per_s: f64,
    pub ln_k_accel_per_s: f64,
    /// Time constant of the bias IIR, s: the fixed variant averages rest samples until it has
    /// seen this much rest, then follows the IIR.
    pub tau_bias_s: f64,
    pub inv_gravity: f64,
}

impl Coefficients {
    pub fn new(p: &Params) -> Coefficients {
        let ln_kb = p.k_bias.ln() * p.reference_rate_hz;
        let ln_ka = if p.k_accel > 0.0 {
            p.k_accel.ln() * p.reference_rate_hz
        } else {
            f64::NEG_INFINITY
        };
        let (still_gyr, hold_samples, hold_s) = match p.variant {
            Variant::Published => (f64::INFINITY, p.tau_rest, 0.0),
            Variant::Fixed => (
                p.still_gyr_rad_s.unwrap_or(f64::INFINITY),
                0,
                p.tau_rest as f64 / p.reference_rate_hz,
            ),
        };
        Coefficients {
            rest: RestParams {
                norm_min: p.rest_norm_min,
                norm_max: p.rest_norm_max,
                still_max: p.still_acc_g,
                gyr_max_rad_s: still_gyr,
                hold_samples,
                hold_s,
            },
            ln_k_bias_per_s: ln_kb,
            ln_k_accel_per_s: ln_ka,
            tau_bias_s: if ln_kb < 0.0 {
                -1.0 / ln_kb
            } else {
                f64::INFINITY
            },
            inv_gravity: 1.0 / p.gravity_m_s2,
        }
    }
}
