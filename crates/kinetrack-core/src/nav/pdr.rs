//! Step-and-heading dead reckoning for a trunk / lower-back sensor.
//!
//! Steps are given (initial-contact times, from `analyse::gait_ic` or a reference). Each step's
//! length comes from the inverted-pendulum model (Zijlstra & Hof, Gait Posture 18:1, 2003):
//! the centre of mass, at height `l` (the sensor height) above the foot, rises and falls by `h`
//! within the step, so the step length is `K · 2·√(2 l h − h²)`. `h` is the step's vertical
//! excursion from the earth-vertical acceleration integrated twice inside the step (velocity
//! with its step mean removed, position with its end-to-end trend removed: the trunk returns to
//! the same height each step). `K` corrects the model for the foot length and double support:
//! 1.25 in Zijlstra & Hof; 1.185 (4.739 / 4) is the value Mobilise-D trained on its own cohorts
//! (all groups, mobgap `SlZijlstra.step_length_scaling_factor_ms_all`), the default. Heading is the mean horizontal direction of the
//! sensor's forward axis over the step, from the orientation filter.
//!
//! Streaming latency: one step (a step's length is known at its end contact).

use serde::{Deserialize, Serialize};

use crate::error::{check, Error, Result};
use crate::nav::checks;
use crate::quat::{self, Quat, Vec3};
use crate::GRAVITY_M_S2;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdrParams {
    /// Height of the sensor above the ground when standing (pendulum length), m.
    pub sensor_height_m: f64,
    /// Inverted-pendulum correction factor (Zijlstra & Hof 2003).
    pub k_factor: f64,
    /// Contacts further apart than this are not one step (a pause between bouts), s.
    pub max_step_s: f64,
    /// Contacts closer than this are not two steps, s.
    pub min_step_s: f64,
    /// The sensor's forward axis in its own frame (x, y, z).
    pub forward_x: f64,
    pub forward_y: f64,
    pub forward_z: f64,
}

impl Default for PdrParams {
    fn default() -> Self {
        PdrParams {
            sensor_height_m: 1.0,
            k_factor: 4.739 / 4.0,
            max_step_s: 1.5,
            min_step_s: 0.25,
            forward_x: 0.0,
            forward_y: 0.0,
            forward_z: 1.0,
        }
    }
}

impl PdrParams {
    pub fn validate(&self) -> Result<()> {
        checks::positive("sensor_height_m", self.sensor_height_m)?;
        checks::positive("k_factor", self.k_factor)?;
        checks::positive("max_step_s", self.max_step_s)?;
        checks::positive("min_step_s", self.min_step_s)?;
        if self.sensor_height_m > 2.5 {
            return Err(Error::value(format!(
                "sensor_height_m = {} m is not a sensor height on a person (mm instead of m?)",
                self.sensor_height_m
            )));
        }
        if quat::vnorm(&self.forward()) < 1e-9 {
            return Err(Error::value("forward axis (forward_x, forward_y, forward_z) is zero"));
        }
        Ok(())
    }
    fn forward(&self) -> Vec3 {
        [self.forward_x, self.forward_y, self.forward_z]
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Steps {
    pub start_s: Vec<f64>,
    pub end_s: Vec<f64>,
    pub length_m: Vec<f64>,
    pub heading_rad: Vec<f64>,
    pub excursion_m: Vec<f64>,
    /// Horizontal position (z = 0) per input sample, piecewise linear within each step.
    pub pos_m: Vec<Vec3>,
}

/// Vertical excursion of one step from its earth-vertical free acceleration samples.
pub fn vertical_excursion(time_s: &[f64], acc_up_m_s2: &[f64]) -> f64 {
    let n = time_s.len();
    if n < 3 {
        return 0.0;
    }
    let mut v = vec![0.0; n];
    for k in 1..n {
        v[k] = v[k - 1] + 0.5 * (acc_up_m_s2[k] + acc_up_m_s2[k - 1]) * (time_s[k] - time_s[k - 1]);
    }
    let dur = time_s[n - 1] - time_s[0];
    let mut mean_v = 0.0;
    for k in 1..n {
        mean_v += 0.5 * (v[k] + v[k - 1]) * (time_s[k] - time_s[k - 1]) / dur;
    }
    let mut h = vec![0.0; n];
    for k in 1..n {
        h[k] = h[k - 1] + 0.5 * (v[k] + v[k - 1] - 2.0 * mean_v) * (time_s[k] - time_s[k - 1]);
    }
    let drift = h[n - 1];
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..n {
        let d = h[k] - drift * (time_s[k] - time_s[0]) / dur;
        lo = lo.min(d);
        hi = hi.max(d);
    }
    hi - lo
}

/// Zijlstra & Hof's step length from the excursion `h` and pendulum length `l`.
pub fn pendulum_step_length(h_m: f64, l_m: f64, k: f64) -> f64 {
    let h = h_m.min(l_m);
    k * 2.0 * (2.0 * l_m * h - h * h).max(0.0).sqrt()
}

pub fn step_and_heading(
    time_s: &[f64],
    quat_: &[Quat],
    acc_m_s2: &[Vec3],
    ic_time_s: &[f64],
    p: &PdrParams,
) -> Result<Steps> {
    p.validate()?;
    check::same_len("time_s", time_s.len(), "quat", quat_.len())?;
    check::same_len("time_s", time_s.len(), "acc_m_s2", acc_m_s2.len())?;
    check::increasing_time(time_s)?;
    check::finite3("acc_m_s2", acc_m_s2)?;
    if ic_time_s.iter().any(|t| !t.is_finite()) || ic_time_s.windows(2).any(|w| w[1] <= w[0]) {
        return Err(Error::time("initial-contact times must be finite and strictly increasing"));
    }
    let up: Vec<f64> = quat_
        .iter()
        .zip(acc_m_s2)
        .map(|(q, a)| quat::rotate(&quat::normalize(q), a)[2] - GRAVITY_M_S2)
        .collect();
    let fwd = p.forward();
    let mut out = Steps {
        start_s: vec![],
        end_s: vec![],
        length_m: vec![],
        heading_rad: vec![],
        excursion_m: vec![],
        pos_m: vec![[0.0; 3]; time_s.len()],
    };
    let idx = |t: f64| time_s.partition_point(|x| *x < t);
    for w in ic_time_s.windows(2) {
        let (t0, t1) = (w[0], w[1]);
        if t1 - t0 > p.max_step_s || t1 - t0 < p.min_step_s {
            continue;
        }
        // Both contacts included: the step runs from the first sample at or after t0 to the first at or after t1.
        let (i0, i1) = (idx(t0), (idx(t1) + 1).min(time_s.len()));
        if i1 < i0 + 3 {
            continue;
        }
        let h = vertical_excursion(&time_s[i0..i1], &up[i0..i1]);
        let (mut e, mut nn) = (0.0, 0.0);
        for q in &quat_[i0..i1] {
            let f = quat::rotate(&quat::normalize(q), &fwd);
            e += f[0];
            nn += f[1];
        }
        out.start_s.push(t0);
        out.end_s.push(t1);
        out.excursion_m.push(h);
        out.length_m.push(pendulum_step_length(h, p.sensor_height_m, p.k_factor));
        out.heading_rad.push(nn.atan2(e));
    }
    // Track: each step moves the position linearly over its own duration.
    let mut base = [0.0; 3];
    let mut s = 0usize;
    for (k, &t) in time_s.iter().enumerate() {
        while s < out.start_s.len() && t >= out.end_s[s] {
            base[0] += out.length_m[s] * out.heading_rad[s].cos();
            base[1] += out.length_m[s] * out.heading_rad[s].sin();
            s += 1;
        }
        let mut pk = base;
        if s < out.start_s.len() && t > out.start_s[s] {
            let f = (t - out.start_s[s]) / (out.end_s[s] - out.start_s[s]);
            pk[0] += f * out.length_m[s] * out.heading_rad[s].cos();
            pk[1] += f * out.length_m[s] * out.heading_rad[s].sin();
        }
        out.pos_m[k] = pk;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn excursion_of_a_sinusoidal_bounce_is_its_peak_to_peak() {
        // z(t) = A sin(2π t / T) over one period: a = −A ω² sin(ω t), excursion 2A.
        let (a_m, t_s) = (0.02, 0.5);
        let w = 2.0 * std::f64::consts::PI / t_s;
        let t: Vec<f64> = (0..=500).map(|k| k as f64 * t_s / 500.0).collect();
        let acc: Vec<f64> = t.iter().map(|x| -a_m * w * w * (w * x).sin()).collect();
        let h = vertical_excursion(&t, &acc);
        assert!((h - 2.0 * a_m).abs() < 1e-4, "{h}");
    }

    #[test]
    fn pendulum_length_matches_geometry() {
        // l = 1, h = 1 − cos 30°: half step = sin 30° = 0.5 → step 1.0 (K = 1).
        let h = 1.0 - (30f64).to_radians().cos();
        assert!((pendulum_step_length(h, 1.0, 1.0) - 1.0).abs() < 1e-12);
    }
}
