//! Step-and-heading dead reckoning for a trunk / lower-back sensor.
//!
//! Steps are given (initial-contact times, from `analyse::gait_ic` or a reference). Each step's
//! length comes from the inverted-pendulum model (Zijlstra & Hof, Gait Posture 18:1, 2003):
//! the centre of mass, at height `l` (the sensor height) above the foot, rises and falls by `h`
//! within the step, so the step length is `K · 2·√(2 l h − h²)`. `h` is the step's vertical
//! excursion, as Mobilise-D computes it (Soltani et al. 2021; mobgap `SlZijlstra`): the
//! earth-vertical acceleration integrated to velocity over the whole recording, high-passed at
//! 1 Hz (4th-order Butterworth, zero phase) to remove integration drift, integrated again; per
//! step, the peak-to-peak of that height after removing its end-to-end trend (the trunk returns
//! to the same height each step). `K` corrects the model for the foot length and double support:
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
    /// High-pass corner applied to the vertical velocity, Hz (Mobilise-D: 1 Hz).
    pub highpass_hz: f64,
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
            highpass_hz: 1.0,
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
        checks::positive("highpass_hz", self.highpass_hz)?;
        checks::positive("min_step_s", self.min_step_s)?;
        if self.sensor_height_m > 2.5 {
            return Err(Error::value(format!(
                "sensor_height_m = {} m is not a sensor height on a person (mm instead of m?)",
                self.sensor_height_m
            )));
        }
        if quat::vnorm(&self.forward()) < 1e-9 {
            return Err(Error::value(
                "forward axis (forward_x, forward_y, forward_z) is zero",
            ));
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

/// One biquad section (direct form I), coefficients normalised by a0.
#[derive(Clone, Copy)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    /// Second-order high-pass by the bilinear transform (pre-warped) with quality factor `q`.
    fn highpass(fc_hz: f64, fs_hz: f64, q: f64) -> Self {
        let w = (std::f64::consts::PI * fc_hz / fs_hz).tan();
        let norm = 1.0 / (1.0 + w / q + w * w);
        Biquad {
            b: [norm, -2.0 * norm, norm],
            a: [2.0 * (w * w - 1.0) * norm, (1.0 - w / q + w * w) * norm],
        }
    }

    fn run(&self, x: &mut [f64]) {
        let (mut x1, mut x2, mut y1, mut y2) = (x[0], x[0], 0.0, 0.0);
        // Start from the steady state of a constant input (a high-pass outputs zero for it).
        for v in x.iter_mut() {
            let y =
                self.b[0] * *v + self.b[1] * x1 + self.b[2] * x2 - self.a[0] * y1 - self.a[1] * y2;
            x2 = x1;
            x1 = *v;
            y2 = y1;
            y1 = y;
            *v = y;
        }
    }
}

/// 4th-order Butterworth high-pass applied forward and backward (zero phase), with odd
/// reflection at both ends against edge transients (as scipy's `sosfiltfilt`).
pub fn highpass_zero_phase(x: &[f64], fc_hz: f64, fs_hz: f64) -> Vec<f64> {
    let n = x.len();
    if n < 4 || !(fc_hz < 0.5 * fs_hz) {
        return x.to_vec();
    }
    let sections = [
        Biquad::highpass(
            fc_hz,
            fs_hz,
            1.0 / (2.0 * (std::f64::consts::PI / 8.0).cos()),
        ),
        Biquad::highpass(
            fc_hz,
            fs_hz,
            1.0 / (2.0 * (3.0 * std::f64::consts::PI / 8.0).cos()),
        ),
    ];
    let pad = (3.0 * fs_hz / fc_hz).round().min((n - 1) as f64) as usize;
    let mut y = Vec::with_capacity(n + 2 * pad);
    for k in (1..=pad).rev() {
        y.push(2.0 * x[0] - x[k]);
    }
    y.extend_from_slice(x);
    for k in 1..=pad {
        y.push(2.0 * x[n - 1] - x[n - 1 - k]);
    }
    for s in &sections {
        s.run(&mut y);
    }
    y.reverse();
    for s in &sections {
        s.run(&mut y);
    }
    y.reverse();
    y[pad..pad + n].to_vec()
}

/// Vertical height of the trunk (up to a constant): vertical acceleration integrated, the
/// velocity high-passed, integrated again. Irregular sampling: the filter runs per sample at the
/// median rate (the thesis device's ±30 % spread in interval shifts the corner by as much).
pub fn vertical_height(time_s: &[f64], acc_up_m_s2: &[f64], highpass_hz: f64) -> Vec<f64> {
    let n = time_s.len();
    let mut v = vec![0.0; n];
    for k in 1..n {
        v[k] = v[k - 1] + 0.5 * (acc_up_m_s2[k] + acc_up_m_s2[k - 1]) * (time_s[k] - time_s[k - 1]);
    }
    let mut dts: Vec<f64> = time_s.windows(2).map(|w| w[1] - w[0]).collect();
    dts.sort_by(|a, b| a.total_cmp(b));
    let fs = if dts.is_empty() {
        1.0
    } else {
        1.0 / dts[dts.len() / 2]
    };
    let vf = highpass_zero_phase(&v, highpass_hz, fs);
    let mut h = vec![0.0; n];
    for k in 1..n {
        h[k] = h[k - 1] + 0.5 * (vf[k] + vf[k - 1]) * (time_s[k] - time_s[k - 1]);
    }
    h
}

/// Peak-to-peak of a height segment after removing its end-to-end trend.
pub fn detrended_ptp(time_s: &[f64], h: &[f64]) -> f64 {
    let n = h.len();
    if n < 2 {
        return 0.0;
    }
    let dur = time_s[n - 1] - time_s[0];
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..n {
        let d = h[k] - h[0] - (h[n - 1] - h[0]) * (time_s[k] - time_s[0]) / dur;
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
        return Err(Error::time(
            "initial-contact times must be finite and strictly increasing",
        ));
    }
    let up: Vec<f64> = quat_
        .iter()
        .zip(acc_m_s2)
        .map(|(q, a)| quat::rotate(&quat::normalize(q), a)[2] - GRAVITY_M_S2)
        .collect();
    let height = vertical_height(time_s, &up, p.highpass_hz);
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
        let h = detrended_ptp(&time_s[i0..i1], &height[i0..i1]);
        let (mut e, mut nn) = (0.0, 0.0);
        for q in &quat_[i0..i1] {
            let f = quat::rotate(&quat::normalize(q), &fwd);
            e += f[0];
            nn += f[1];
        }
        out.start_s.push(t0);
        out.end_s.push(t1);
        out.excursion_m.push(h);
        out.length_m
            .push(pendulum_step_length(h, p.sensor_height_m, p.k_factor));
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
    fn highpass_removes_drift_and_keeps_the_step_band() {
        // 100 Hz: a ramp (integration drift) plus a 2 Hz bounce; the filter keeps the bounce.
        let t: Vec<f64> = (0..3000).map(|k| k as f64 / 100.0).collect();
        let w = 2.0 * std::f64::consts::PI * 2.0;
        let x: Vec<f64> = t.iter().map(|s| 0.3 * s + 0.1 * (w * s).sin()).collect();
        let y = highpass_zero_phase(&x, 1.0, 100.0);
        for k in 500..2500 {
            // |H(2 Hz)|² of a 4th-order Butterworth at 1 Hz (forward and backward): 2⁸ / (1 + 2⁸).
            let gain = 256.0 / 257.0;
            assert!(
                (y[k] - gain * 0.1 * (w * t[k]).sin()).abs() < 0.002,
                "{k}: {}",
                y[k]
            );
        }
    }

    #[test]
    fn pendulum_length_matches_geometry() {
        // l = 1, h = 1 − cos 30°: half step = sin 30° = 0.5 → step 1.0 (K = 1).
        let h = 1.0 - (30f64).to_radians().cos();
        assert!((pendulum_step_length(h, 1.0, 1.0) - 1.0).abs() < 1e-12);
    }
}
