//! Parameters of the fall detector (`super::FallDetector`), in physical units, with their
//! reasons; serde defaults are the shipped settings.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::GRAVITY_M_S2;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// |specific force| that opens a candidate: 1.6 g, below the thesis parts' 1.7 g rail.
    pub trigger_m_s2: f64,
    /// The candidate's peak is the largest |a| within this time of the first crossing.
    pub peak_search_s: f64,
    /// No new candidate opens within this time after the previous peak.
    pub refractory_s: f64,
    /// Context before the peak (pre-fall posture and activity).
    pub pre_s: f64,
    /// Context after the peak, and the decision latency.
    pub post_s: f64,
    /// The peak |a| feature is capped here (1.7 g, the smallest range kinetrack supports), so
    /// the model sees the same impact feature whether or not the device clips, and whichever
    /// axes clip. Above it, the impact shows through its duration (high_acc_time_s).
    pub acc_cap_m_s2: f64,
    /// |a| counted as "high" for the impact duration (the saturated signature): 1.5 g.
    pub high_acc_m_s2: f64,
    /// Largest sample step given full weight (longer gaps count as this much).
    pub max_dt_s: f64,
    /// Probability at or above which a candidate raises a fall alarm.
    pub alarm_probability: f64,
    /// Lying this long after a fall raises the long-lie alert.
    pub long_lie_s: f64,
    /// Trunk this far from its pre-fall upright direction counts as lying ...
    pub lying_angle_rad: f64,
    /// ... and back within this angle as having got up.
    pub upright_angle_rad: f64,
    /// Time constant of the low-pass gravity estimate used for lying.
    pub gravity_tau_s: f64,
    /// Walking — the one activity that is surely upright — is |a| varying with a standard
    /// deviation in this band (over `activity_tau_s`) for at least `walking_min_s`; the
    /// sensor's upright direction is then learned from it with time constant `upright_tau_s`.
    pub walking_std_min_m_s2: f64,
    pub walking_std_max_m_s2: f64,
    pub walking_min_s: f64,
    pub activity_tau_s: f64,
    pub upright_tau_s: f64,
    /// |a| below this fraction of the device's own resting |a| counts as free fall (0.6:
    /// the body is then less than 60 % supported).
    pub free_fall_fraction: f64,
    /// The posture at the decision is the mean gravity direction over the last
    /// `end_window_s` before it (does the trunk stay down, or is it coming back up?).
    pub end_window_s: f64,
    /// Samples whose specific force is this far from the upright direction count as the
    /// trunk horizontal (60°: lying, not sitting back).
    pub horizontal_angle_rad: f64,
    /// At rest after the impact: |ω| below `rest_gyr_rad_s` and |a| within `rest_acc_m_s2`
    /// of the resting |a| for `rest_min_s`.
    pub rest_gyr_rad_s: f64,
    pub rest_acc_m_s2: f64,
    pub rest_min_s: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            trigger_m_s2: 1.6 * GRAVITY_M_S2,
            peak_search_s: 1.0,
            refractory_s: 1.0,
            pre_s: 3.0,
            post_s: 3.0,
            acc_cap_m_s2: 1.7 * GRAVITY_M_S2,
            high_acc_m_s2: 1.5 * GRAVITY_M_S2,
            max_dt_s: 0.1,
            alarm_probability: 0.5,
            long_lie_s: 60.0,
            lying_angle_rad: 45f64.to_radians(),
            upright_angle_rad: 30f64.to_radians(),
            gravity_tau_s: 1.0,
            walking_std_min_m_s2: 0.06 * GRAVITY_M_S2,
            walking_std_max_m_s2: 0.6 * GRAVITY_M_S2,
            walking_min_s: 3.0,
            activity_tau_s: 0.5,
            upright_tau_s: 10.0,
            free_fall_fraction: 0.6,
            end_window_s: 0.5,
            horizontal_angle_rad: 60f64.to_radians(),
            rest_gyr_rad_s: 0.35,
            rest_acc_m_s2: 0.1 * GRAVITY_M_S2,
            rest_min_s: 0.5,
        }
    }
}

impl Params {
    pub fn validate(&self) -> Result<()> {
        let pos = [
            ("trigger_m_s2", self.trigger_m_s2),
            ("peak_search_s", self.peak_search_s),
            ("pre_s", self.pre_s),
            ("post_s", self.post_s),
            ("max_dt_s", self.max_dt_s),
            ("long_lie_s", self.long_lie_s),
            ("gravity_tau_s", self.gravity_tau_s),
            ("walking_std_max_m_s2", self.walking_std_max_m_s2),
            ("activity_tau_s", self.activity_tau_s),
            ("upright_tau_s", self.upright_tau_s),
            ("free_fall_fraction", self.free_fall_fraction),
            ("end_window_s", self.end_window_s),
            ("horizontal_angle_rad", self.horizontal_angle_rad),
            ("rest_gyr_rad_s", self.rest_gyr_rad_s),
            ("rest_acc_m_s2", self.rest_acc_m_s2),
            ("rest_min_s", self.rest_min_s),
        ];
        for (n, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::value(format!(
                    "fall detector parameter {n} must be positive; got {v}"
                )));
            }
        }
        if self.pre_s < 1.5 || self.post_s < 1.5 {
            return Err(Error::value("fall detector pre_s and post_s must be at least 1.5 s (features use ±1 s around the peak)"));
        }
        if self.end_window_s >= self.post_s {
            return Err(Error::value(
                "fall detector end_window_s must be shorter than post_s",
            ));
        }
        if !(0.0..=1.0).contains(&self.alarm_probability) {
            return Err(Error::value(format!(
                "alarm_probability must be in [0, 1]; got {}",
                self.alarm_probability
            )));
        }
        if !(self.upright_angle_rad < self.lying_angle_rad) {
            return Err(Error::value(
                "upright_angle_rad must be smaller than lying_angle_rad",
            ));
        }
        Ok(())
    }
}
