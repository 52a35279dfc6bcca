//! Step-and-heading dead reckoning for a trunk / lower-back sensor.
//!
//! Steps are given (initial-contact times, from `analyse::gait_ic` or a reference). Each step's
//! length comes from the inverted-pendulum model (Zijlstra & Hof, Gait Posture 18:1, 2003):
//! the centre of mass, at height `l` (the sensor height) above the foot, rises and falls by `h`
//! within the step, so the step length is `K · 2·√(2 l h − h²)`. `h` is the step's vertical
//! excursion, measured as Mobilise-D does (Soltani et al. 2021; mobgap `SlZijlstra`) with two
//! differences: the earth-vertical acceleration (from the orientation, not the sensor axis)
//! integrated to velocity over the whole recording, high-passed at 1 Hz (4th-order Butterworth,
//! zero phase) against integration drift, integrated again; per step, the peak-to-peak of that
//! height after removing its end-to-end trend (the trunk returns to the same height each step;
//! mobgap takes the raw peak-to-peak — on the Mobilise-D daily-life trials the trend removal
//! lowers stride-length MAE by about 0.02 m, docs/position.md). `K` corrects the model for the
//! foot length and double support (the feet reach beyond the pendulum's point of contact):
//! 1.25 in Zijlstra & Hof (leg length as `l`), 1.185 (4.739 / 4) in Mobilise-D's all-cohort
//! training and 1.147 in mobgap's default (both with the sensor height as `l`). The default,
//! 1.17, is the value best on the worst development participant by leave-subjects-out over
//! the full-rate sensor and the thesis device together (`kinetrack bench gait`: chosen on
//! either participant alone it is 1.17 too; the score is the larger of the stride-length and
//! walking-speed error per bout, each over its issue-16 goal; docs/analysis.md). Heading is
//! the mean horizontal direction of the sensor's forward axis over the step, from the
//! orientation filter.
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
    /// Accelerometer range per axis, m/s², when known: a step with a sample at ≥ 98 % of it is
    /// flagged `clipped` (the cut heel-strike peak biases its excursion; the thesis device's
    /// ±1.7 g is within reach of a trunk's heel-strike peaks).
    #[serde(default)]
    pub acc_range_m_s2: Option<f64>,
}

impl Default for PdrParams {
    fn default() -> Self {
        PdrParams {
            sensor_height_m: 1.0,
            k_factor: 1.17,
            highpass_hz: 1.0,
            max_step_s: 1.5,
            min_step_s: 0.25,
            forward_x: 0.0,
            forward_y: 0.0,
            forward_z: 1.0,
            acc_range_m_s2: None,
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
        if let Some(r) = self.acc_range_m_s2 {
            checks::positive("acc_range_m_s2", r)?;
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
    /// QC per step: samples in it, and whether any reached the accelerometer range.
    pub n_samples: Vec<usize>,
    pub clipped: Vec<bool>,
    /// QC: consecutive contacts not taken as a step — further apart than `max_step_s` (pauses)
    /// or closer than `min_step_s` / with fewer than 3 samples (too short).
    pub skipped_pauses: usize,
    pub skipped_short: usize,
    /// Horizontal position (z = 0) per input sample, piecewise linear within each step.
    pub pos_m: Vec<Vec3>,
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
        n_samples: vec![],
        clipped: vec![],
        skipped_pauses: 0,
        skipped_short: 0,
        pos_m: vec![[0.0; 3]; time_s.len()],
    };
    let clip_level = p.acc_range_m_s2.map(|r| 0.98 * r);
    let idx = |t: f64| time_s.partition_point(|x| *x < t);
    for w in ic_time_s.windows(2) {
        let (t0, t1) = (w[0], w[1]);
        if t1 - t0 > p.max_step_s {
            out.skipped_pauses += 1;
            continue;
        }
        // Both contacts included: the step runs from the first sample at or after t0 to the first at or after t1.
        let (i0, i1) = (idx(t0), (idx(t1) + 1).min(time_s.len()));
        if t1 - t0 < p.min_step_s || i1 < i0 + 3 {
            out.skipped_short += 1;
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
        out.n_samples.push(i1 - i0);
        out.clipped.push(clip_level.is_some_and(|c| {
            acc_m_s2[i0..i1]
                .iter()
                .any(|a| a.iter().any(|x| x.abs() >= c))
        }));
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

    /// 100 Hz, sensor z up and level (identity orientation), standing 3 s, then a vertical
    /// bounce z = A sin(2π t / T) for `n` steps with contacts every T, then standing 3 s.
    fn bounce(a_m: f64, t_s: f64, n: usize) -> (Vec<f64>, Vec<Quat>, Vec<Vec3>, Vec<f64>) {
        let w = 2.0 * std::f64::consts::PI / t_s;
        let total = 6.0 + n as f64 * t_s;
        let t: Vec<f64> = (0..(total * 100.0) as usize)
            .map(|k| k as f64 / 100.0)
            .collect();
        let acc = t
            .iter()
            .map(|&x| {
                let u = x - 3.0;
                let up = if u > 0.0 && u < n as f64 * t_s {
                    -a_m * w * w * (w * u).sin()
                } else {
                    0.0
                };
                [0.0, 0.0, GRAVITY_M_S2 + up]
            })
            .collect();
        let ic = (0..=n).map(|k| 3.0 + k as f64 * t_s).collect();
        let q = vec![[1.0, 0.0, 0.0, 0.0]; t.len()];
        (t, q, acc, ic)
    }

    #[test]
    fn excursion_of_a_sinusoidal_bounce_is_its_peak_to_peak() {
        let (a_m, t_s) = (0.02, 0.5);
        let (t, q, acc, ic) = bounce(a_m, t_s, 12);
        let s = step_and_heading(&t, &q, &acc, &ic, &PdrParams::default()).unwrap();
        assert_eq!(s.excursion_m.len(), 12);
        // Interior steps: the 1 Hz high-pass keeps a 2 Hz bounce at |H|² = 2⁸ / (1 + 2⁸).
        for h in &s.excursion_m[3..9] {
            assert!((h - 2.0 * a_m * 256.0 / 257.0).abs() < 4e-4, "{h}");
        }
        assert!(s.clipped.iter().all(|c| !c));
        assert!(s.n_samples.iter().all(|&n| n == 51));
    }

    #[test]
    fn steps_reaching_the_range_are_flagged_and_skipped_contacts_counted() {
        // Bounce peaks: g + A ω² = 9.81 + 0.02 · (4π)² ≈ 12.97 m/s².
        let (t, q, acc, mut ic) = bounce(0.02, 0.5, 12);
        let p = PdrParams {
            acc_range_m_s2: Some(12.5),
            ..PdrParams::default()
        };
        ic.insert(4, ic[3] + 0.01); // two contacts 10 ms apart: not a step
        ic.remove(9); // a 1 s gap is still a step…
        let mut far = ic.clone();
        far.push(ic[ic.len() - 1] + 2.0); // …a 2 s one is a pause
        let s = step_and_heading(&t, &q, &acc, &far, &p).unwrap();
        assert!(s.clipped[1..s.clipped.len() - 1].iter().all(|c| *c));
        assert_eq!((s.skipped_short, s.skipped_pauses), (1, 1));
        let unclipped = PdrParams {
            acc_range_m_s2: Some(20.0),
            ..PdrParams::default()
        };
        let s = step_and_heading(&t, &q, &acc, &far, &unclipped).unwrap();
        assert!(s.clipped.iter().all(|c| !c));
        let bad = PdrParams {
            acc_range_m_s2: Some(-1.0),
            ..PdrParams::default()
        };
        assert!(step_and_heading(&t, &q, &acc, &ic, &bad).is_err());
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
