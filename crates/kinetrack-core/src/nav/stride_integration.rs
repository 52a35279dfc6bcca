//! Stride-wise zero-velocity integration of a foot-mounted IMU (Mariani et al. 2010; Rampp et al.
//! 2015; gaitmap's ForwardBackwardIntegration), a constant-cost alternative to the ESKF + RTS.
//!
//! 1. Orientation: gyro strapdown (trapezoid rate over the real intervals) forward and backward
//!    from the first stance, levelled there from its mean specific force, the gyro bias from that
//!    stance if it is truly still. At every
//!    stance the tilt error is measured from the stance's mean specific force in earth frame (the
//!    foot feels nearly only gravity there); the measurements are averaged over the stances within
//!    ± `tilt_window_s` and removed, interpolated in time between stances; heading is carried
//!    through. (One stance alone is a noisy level: on the x-io loop per-stance re-levelling gave a
//!    loop closure of 0.165 m, averaged over ± 3 s 0.026 m in one piece, 0.035 m in the 30 s
//!    segments below.)
//! 2. Velocity: the free acceleration is integrated from the last sample of one stance (v = 0) to
//!    the first sample of the next; what is left at the end is drift and is removed along the
//!    swing. The shape of that removal is the RTS solution for a velocity error that is a random
//!    walk with variance `dt (1 + (|ȧ| / jerk_ref)²)` per interval: white sensor noise gives the
//!    linear ramp, and where the specific force changes fast — heel strike, where impacts are
//!    sampled in a few samples and can clip the accelerometer — the error grows most, so that is
//!    where most of the drift is removed. On the gaitmap example (16 g impacts, ±16 g parts) this
//!    moved stride-length MAE from 4.9 to 1.5 cm; `jerk_ref_m_s3 = 0` gives the linear ramp.
//! 3. Position: trapezoid integral of the corrected velocity; stance holds it still.
//!
//! Samples before the first and after the last stance are treated as still (velocity zero).
//! Streaming (`StrideIntegrator`): a segment is closed and emitted at the first stance sample
//! after `SEGMENT_S` = 30 s, so the latency is up to 30 s plus one stride (the method itself needs
//! only one stride plus `tilt_window_s`; emitting per stride is not implemented).

use serde::{Deserialize, Serialize};

use crate::error::{check, Error, Result};
use crate::nav::checks;
use crate::nav::zupt_eskf::Output;
use crate::quat::{self, Quat, Vec3};
use crate::GRAVITY_M_S2;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrideParams {
    /// Rate of change of specific force at which the velocity error grows twice as fast as from
    /// white noise, m/s³ (0: linear drift removal).
    pub jerk_ref_m_s3: f64,
    /// Re-level the tilt from the stances' mean specific force.
    pub relevel: bool,
    /// Half-width of the window over which the stances' tilt measurements are averaged, s.
    pub tilt_window_s: f64,
}

impl Default for StrideParams {
    fn default() -> Self {
        StrideParams {
            jerk_ref_m_s3: 1000.0,
            relevel: true,
            tilt_window_s: 3.0,
        }
    }
}

impl StrideParams {
    pub fn validate(&self) -> Result<()> {
        if !(self.jerk_ref_m_s3 >= 0.0) || !self.jerk_ref_m_s3.is_finite() {
            return Err(Error::value(format!(
                "jerk_ref_m_s3 must be ≥ 0 (0 = linear drift removal); got {}",
                self.jerk_ref_m_s3
            )));
        }
        if !(self.tilt_window_s >= 0.0) || !self.tilt_window_s.is_finite() {
            return Err(Error::value(format!(
                "tilt_window_s must be ≥ 0; got {}",
                self.tilt_window_s
            )));
        }
        Ok(())
    }
}

/// Half-open sample ranges [start, end) of the stance runs.
pub fn stance_runs(stance: &[bool]) -> Vec<(usize, usize)> {
    let mut runs = Vec::new();
    let mut k = 0;
    let n = stance.len();
    while k < n {
        if !stance[k] {
            k += 1;
            continue;
        }
        let s = k;
        while k < n && stance[k] {
            k += 1;
        }
        runs.push((s, k));
    }
    runs
}

/// Quaternion of a rotation vector. The steps here are small (|r| < 0.1 rad: 20 rad/s at
/// 200 Hz), where the half-angle series to h⁶ agrees with it to rounding (1e-15) and avoids `sin_cos`, a tenth
/// of the run time.
fn rotvec_quat(r: &Vec3) -> Quat {
    let a2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    if a2 >= 0.01 {
        return quat::from_rotvec(r);
    }
    let h2 = 0.25 * a2;
    let c = 1.0 - h2 / 2.0 * (1.0 - h2 / 12.0 * (1.0 - h2 / 30.0));
    let s = 0.5 * (1.0 - h2 / 6.0 * (1.0 - h2 / 20.0 * (1.0 - h2 / 42.0)));
    [c, s * r[0], s * r[1], s * r[2]]
}

/// Rotation vector (horizontal) that turns the earth-frame direction `f` onto +z.
fn tilt_correction(f: &Vec3) -> Vec3 {
    let n = quat::vnorm(f);
    if !(n > 0.0) {
        return [0.0; 3];
    }
    let u = [f[0] / n, f[1] / n, f[2] / n];
    // u × ẑ = (u_y, −u_x, 0)
    let ax = [u[1], -u[0], 0.0];
    let s = quat::vnorm(&ax);
    if s < 1e-15 {
        return [0.0; 3];
    }
    let ang = s.atan2(u[2]);
    [ax[0] / s * ang, ax[1] / s * ang, 0.0]
}

/// Weighted mean of the measurements within ± `half_s` of each one's time (sliding window, O(n)).
fn window_mean(meas: &[(f64, f64, Vec3)], half_s: f64) -> Vec<(f64, Vec3)> {
    let (mut lo, mut hi) = (0usize, 0usize);
    let mut acc = [0.0; 3];
    let mut wsum = 0.0;
    meas.iter()
        .map(|&(t, _, _)| {
            while hi < meas.len() && meas[hi].0 <= t + half_s {
                let (_, w, c) = meas[hi];
                for j in 0..3 {
                    acc[j] += w * c[j];
                }
                wsum += w;
                hi += 1;
            }
            while meas[lo].0 < t - half_s {
                let (_, w, c) = meas[lo];
                for j in 0..3 {
                    acc[j] -= w * c[j];
                }
                wsum -= w;
                lo += 1;
            }
            (t, [acc[0] / wsum, acc[1] / wsum, acc[2] / wsum])
        })
        .collect()
}

/// Integrate a whole trial stride by stride given stance and stillness flags (the streaming
/// integrator fed everything at once).
pub fn run(
    time_s: &[f64],
    gyr: &[Vec3],
    acc: &[Vec3],
    stance: &[bool],
    still: &[bool],
    params: &StrideParams,
) -> Result<Vec<Output>> {
    params.validate()?;
    checks::imu(time_s, gyr, acc)?;
    check::same_len("time_s", time_s.len(), "stance", stance.len())?;
    check::same_len("time_s", time_s.len(), "still", still.len())?;
    let n = time_s.len();
    // Segment ends exactly where the streaming integrator closes them; consecutive segments
    // share their boundary sample (the anchor), whose output is the first segment's.
    let mut ends = Vec::new();
    let mut start = 0usize;
    for k in 1..n {
        let buffered = if ends.is_empty() { k + 1 } else { k - start };
        if buffered >= 2 && stance[k] && stance[k - 1] && time_s[k] - time_s[start] >= SEGMENT_S {
            ends.push(k);
            start = k;
        }
    }
    let first_end = ends.first().map_or(n, |e| e + 1);
    let (q0, bias) = first_level(
        &gyr[..first_end],
        &acc[..first_end],
        &stance[..first_end],
        &still[..first_end],
    )?;
    let mut out = Vec::with_capacity(n);
    integrate(
        &time_s[..first_end],
        &gyr[..first_end],
        &acc[..first_end],
        &stance[..first_end],
        q0,
        [0.0; 3],
        bias,
        params,
        &mut out,
    );
    let mut seg = first_end - 1;
    for i in 0..ends.len() {
        let end = ends.get(i + 1).map_or(n, |e| e + 1);
        let anchor = out.pop().expect("segment has its boundary sample");
        // The anchor counts as stance (it is) in its new segment.
        let mut st = stance[seg..end].to_vec();
        st[0] = true;
        integrate(
            &time_s[seg..end],
            &gyr[seg..end],
            &acc[seg..end],
            &st,
            anchor.quat,
            anchor.pos_m,
            bias,
            params,
            &mut out,
        );
        out[seg] = anchor;
        seg = end - 1;
    }
    Ok(out)
}

/// Level and gyro bias from the first stance of the first segment.
fn first_level(
    gyr: &[Vec3],
    acc: &[Vec3],
    stance: &[bool],
    still: &[bool],
) -> Result<(Quat, Vec3)> {
    if !stance.iter().any(|x| *x) {
        return Err(Error::value(
            "no stance phase detected: zero-velocity navigation needs the foot to be still at \
             times (is this a foot-mounted walk?)",
        ));
    }
    let (acc0, bias) = crate::nav::rts::initial_level(gyr, acc, stance, still);
    let n0 = quat::vnorm(&acc0);
    if !(n0 > 0.5 * GRAVITY_M_S2 && n0 < 1.5 * GRAVITY_M_S2) {
        return Err(Error::value(format!(
            "first stance's specific force {acc0:?} (|f| = {n0:.2} m/s²) is not gravity: the \
             sensor is not still there"
        )));
    }
    Ok((quat::from_gravity(&acc0), bias))
}

/// Length after which a segment is closed at the next sample inside a stance, s. Memory is one
/// segment; the tilt window does not reach across segments.
pub const SEGMENT_S: f64 = 30.0;

/// The last emitted sample of the previous segment (inside a stance: velocity zero).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Anchor {
    pub time_s: f64,
    pub gyr_rad_s: Vec3,
    pub acc_m_s2: Vec3,
    pub quat: Quat,
    pub pos_m: Vec3,
}

/// Running state: the gyro bias (once the first segment fixed it), the anchor, and the samples
/// of the open segment.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StrideState {
    pub gyr_bias_rad_s: Option<Vec3>,
    pub anchor: Option<Anchor>,
    pub time_s: Vec<f64>,
    pub gyr_rad_s: Vec<Vec3>,
    pub acc_m_s2: Vec<Vec3>,
    pub stance: Vec<bool>,
    pub still: Vec<bool>,
}

/// Streaming stride-wise integration. Samples come out once their segment is closed (at a
/// stance after `SEGMENT_S`) or at `finish`; `state`/`set_state` save and restore it, and
/// resuming equals running straight through.
pub struct StrideIntegrator {
    params: StrideParams,
    st: StrideState,
}

impl StrideIntegrator {
    pub fn new(params: StrideParams) -> Result<Self> {
        params.validate()?;
        Ok(StrideIntegrator {
            params,
            st: StrideState::default(),
        })
    }

    pub fn params(&self) -> &StrideParams {
        &self.params
    }

    pub fn state(&self) -> StrideState {
        self.st.clone()
    }

    pub fn set_state(&mut self, s: &StrideState) -> Result<()> {
        let n = s.time_s.len();
        if s.gyr_rad_s.len() != n
            || s.acc_m_s2.len() != n
            || s.stance.len() != n
            || s.still.len() != n
        {
            return Err(Error::state(
                "stride state: buffered columns differ in length",
            ));
        }
        self.st = s.clone();
        Ok(())
    }

    fn last_time(&self) -> Option<f64> {
        self.st
            .time_s
            .last()
            .copied()
            .or(self.st.anchor.as_ref().map(|a| a.time_s))
    }

    /// Append samples; returns the outputs of every segment closed by them.
    pub fn push(
        &mut self,
        time_s: &[f64],
        gyr: &[Vec3],
        acc: &[Vec3],
        stance: &[bool],
        still: &[bool],
    ) -> Result<Vec<Output>> {
        check::same_len("time_s", time_s.len(), "gyr_rad_s", gyr.len())?;
        check::same_len("time_s", time_s.len(), "acc_m_s2", acc.len())?;
        check::same_len("time_s", time_s.len(), "stance", stance.len())?;
        check::same_len("time_s", time_s.len(), "still", still.len())?;
        check::finite3("gyr_rad_s", gyr)?;
        check::finite3("acc_m_s2", acc)?;
        let mut out = Vec::new();
        for k in 0..time_s.len() {
            if let Some(t0) = self.last_time() {
                if !(time_s[k] > t0) || !time_s[k].is_finite() {
                    return Err(Error::time(format!(
                        "time must increase: {} s after {t0} s",
                        time_s[k]
                    )));
                }
            }
            let b = &mut self.st;
            b.time_s.push(time_s[k]);
            b.gyr_rad_s.push(gyr[k]);
            b.acc_m_s2.push(acc[k]);
            b.stance.push(stance[k]);
            b.still.push(still[k]);
            let m = b.time_s.len();
            let start = b.anchor.as_ref().map_or(b.time_s[0], |a| a.time_s);
            if m >= 2 && stance[k] && b.stance[m - 2] && time_s[k] - start >= SEGMENT_S {
                out.extend(self.close()?);
            }
        }
        Ok(out)
    }

    /// Integrate what is buffered (the end of the trial).
    pub fn finish(&mut self) -> Result<Vec<Output>> {
        if self.st.time_s.is_empty() {
            return Ok(Vec::new());
        }
        self.close()
    }

    fn close(&mut self) -> Result<Vec<Output>> {
        let b = std::mem::take(&mut self.st);
        let (bias, anchor) = (b.gyr_bias_rad_s, b.anchor.clone());
        let (mut t, mut g, mut a, mut s, mut w) =
            (b.time_s, b.gyr_rad_s, b.acc_m_s2, b.stance, b.still);
        let (q0, p0, bias) = match (&anchor, bias) {
            (Some(an), Some(bias)) => {
                t.insert(0, an.time_s);
                g.insert(0, an.gyr_rad_s);
                a.insert(0, an.acc_m_s2);
                s.insert(0, true);
                w.insert(0, false);
                (an.quat, an.pos_m, bias)
            }
            _ => match first_level(&g, &a, &s, &w) {
                Ok((q0, bias)) => (q0, [0.0; 3], bias),
                Err(e) => {
                    // Keep the samples: a caller may still decide what to do with them.
                    self.st = StrideState {
                        gyr_bias_rad_s: bias,
                        anchor,
                        time_s: t,
                        gyr_rad_s: g,
                        acc_m_s2: a,
                        stance: s,
                        still: w,
                    };
                    return Err(e);
                }
            },
        };
        let skip = usize::from(anchor.is_some());
        let mut outs = Vec::with_capacity(t.len());
        integrate(&t, &g, &a, &s, q0, p0, bias, &self.params, &mut outs);
        let last = t.len() - 1;
        self.st.gyr_bias_rad_s = Some(bias);
        self.st.anchor = Some(Anchor {
            time_s: t[last],
            gyr_rad_s: g[last],
            acc_m_s2: a[last],
            quat: outs[last].quat,
            pos_m: outs[last].pos_m,
        });
        Ok(outs.into_iter().skip(skip).collect())
    }
}

/// One segment, appended to `out`: sample 0 has orientation `q0` and position `p0`. Works in
/// place in the output rows (one allocation per trial; large temporaries cost page faults).
#[allow(clippy::too_many_arguments)]
fn integrate(
    time_s: &[f64],
    gyr: &[Vec3],
    acc: &[Vec3],
    stance: &[bool],
    q0: Quat,
    p0: Vec3,
    bias: Vec3,
    params: &StrideParams,
    out: &mut Vec<Output>,
) {
    let n = time_s.len();
    let base = out.len();
    let runs = stance_runs(stance);
    // 1. Gyro strapdown from the first stance (where `q0` was levelled), forward to the end
    // and backward to the start (a trial may begin in motion).
    let s0 = runs.first().map_or(0, |r| r.0);
    out.resize(
        base + n,
        Output {
            pos_m: p0,
            vel_m_s: [0.0; 3],
            quat: q0,
            gyr_bias_rad_s: bias,
        },
    );
    let step = |k: usize, sign: f64| {
        let dt = sign * (time_s[k] - time_s[k - 1]);
        [
            (0.5 * (gyr[k - 1][0] + gyr[k][0]) - bias[0]) * dt,
            (0.5 * (gyr[k - 1][1] + gyr[k][1]) - bias[1]) * dt,
            (0.5 * (gyr[k - 1][2] + gyr[k][2]) - bias[2]) * dt,
        ]
    };
    let mut q = q0;
    for k in s0 + 1..n {
        q = quat::normalize(&quat::mul(&q, &rotvec_quat(&step(k, 1.0))));
        out[base + k].quat = q;
    }
    let mut q = q0;
    for k in (1..=s0).rev() {
        q = quat::normalize(&quat::mul(&q, &rotvec_quat(&step(k, -1.0))));
        out[base + k - 1].quat = q;
    }
    let o = &mut out[base..];

    // Tilt corrections: one measurement per stance, averaged over the stances within
    // ± tilt_window_s (a rolling foot's stance is only nearly static, so one stance's mean force
    // is a noisy level; the tilt error itself changes slowly), interpolated in time between
    // the stance centres.
    if params.relevel && !runs.is_empty() {
        let meas: Vec<(f64, f64, Vec3)> = runs
            .iter()
            .map(|&(s, e)| {
                let mut f = [0.0; 3];
                for k in s..e {
                    let fe = quat::rotate(&o[k].quat, &acc[k]);
                    for j in 0..3 {
                        f[j] += fe[j];
                    }
                }
                let centre = 0.5 * (time_s[s] + time_s[e - 1]);
                let weight = time_s[e - 1] - time_s[s] + 1e-3;
                (centre, weight, tilt_correction(&f))
            })
            .collect();
        let smoothed = window_mean(&meas, params.tilt_window_s);
        let mut i = 0;
        for k in 0..n {
            while i + 1 < smoothed.len() && smoothed[i + 1].0 <= time_s[k] {
                i += 1;
            }
            let (t0, c0) = smoothed[i];
            let c = match smoothed.get(i + 1) {
                Some(&(t1, c1)) if time_s[k] > t0 => {
                    let f = (time_s[k] - t0) / (t1 - t0);
                    [
                        c0[0] + (c1[0] - c0[0]) * f,
                        c0[1] + (c1[1] - c0[1]) * f,
                        0.0,
                    ]
                }
                _ => c0,
            };
            o[k].quat = quat::normalize(&quat::mul(&rotvec_quat(&c), &o[k].quat));
        }
    }

    // 2. Velocity per swing, drift removed with the jerk-weighted shape.
    let free = |q: &Quat, k: usize| {
        let mut a = quat::rotate(q, &acc[k]);
        a[2] -= GRAVITY_M_S2;
        a
    };
    let inv_j2 = if params.jerk_ref_m_s3 > 0.0 {
        1.0 / (params.jerk_ref_m_s3 * params.jerk_ref_m_s3)
    } else {
        0.0
    };
    let mut weight: Vec<f64> = Vec::new();
    for w in runs.windows(2) {
        let (a, b) = (w[0].1 - 1, w[1].0);
        weight.clear();
        let mut prev = free(&o[a].quat, a);
        let mut v = [0.0; 3];
        let mut wsum = 0.0;
        for k in a + 1..=b {
            let dt = time_s[k] - time_s[k - 1];
            let cur = free(&o[k].quat, k);
            for j in 0..3 {
                v[j] += 0.5 * (prev[j] + cur[j]) * dt;
            }
            prev = cur;
            o[k].vel_m_s = v;
            let da = quat::vnorm(&quat::vsub(&acc[k], &acc[k - 1]));
            wsum += dt * (1.0 + da * da / (dt * dt) * inv_j2);
            weight.push(wsum);
        }
        for (i, k) in (a + 1..=b).enumerate() {
            let f = weight[i] / wsum;
            for j in 0..3 {
                o[k].vel_m_s[j] -= v[j] * f;
            }
        }
    }

    // 3. Position.
    let mut p = p0;
    for k in 1..n {
        let dt = time_s[k] - time_s[k - 1];
        for j in 0..3 {
            p[j] += 0.5 * (o[k - 1].vel_m_s[j] + o[k].vel_m_s[j]) * dt;
        }
        o[k].pos_m = p;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 200 Hz, still 1 s, then `strides` of 0.6 s swing with a smooth forward velocity bump of
    /// `len` m, 0.4 s stance; sensor level (no rotation).
    fn walk(strides: usize, len: f64) -> (Vec<f64>, Vec<Vec3>, Vec<Vec3>, Vec<bool>, Vec<f64>) {
        let (mut t, mut g, mut a, mut st, mut x) = (vec![], vec![], vec![], vec![], vec![]);
        let n = (200.0 * (1.0 + strides as f64)) as usize + 200;
        for k in 0..n {
            let tk = k as f64 / 200.0;
            let (i, ph) = if tk < 1.0 {
                (0, -1.0)
            } else {
                (((tk - 1.0) / 1.0) as usize, (tk - 1.0) % 1.0)
            };
            let swing = tk >= 1.0 && i < strides && ph < 0.6;
            // v = len/0.6 · (1 − cos(2π ph/0.6)), a = its derivative
            let w = 2.0 * std::f64::consts::PI / 0.6;
            let acc_x = if swing {
                len / 0.6 * w * (w * ph).sin()
            } else {
                0.0
            };
            let done = (i.min(strides)) as f64 * len
                + if swing {
                    len / 0.6 * (ph - (w * ph).sin() / w)
                } else if tk >= 1.0 && i < strides {
                    len
                } else {
                    0.0
                };
            t.push(tk);
            g.push([0.0; 3]);
            a.push([acc_x, 0.0, GRAVITY_M_S2]);
            st.push(!swing);
            x.push(done);
        }
        (t, g, a, st, x)
    }

    #[test]
    fn level_strides_are_exact_and_stance_is_still() {
        let (t, g, a, st, x) = walk(5, 1.2);
        let out = run(&t, &g, &a, &st, &st, &StrideParams::default()).unwrap();
        for k in 0..t.len() {
            assert!(
                (out[k].pos_m[0] - x[k]).abs() < 2e-3,
                "k {k}: {} vs {}",
                out[k].pos_m[0],
                x[k]
            );
            if st[k] {
                assert!(quat::vnorm(&out[k].vel_m_s) < 1e-12);
            }
        }
    }

    #[test]
    fn constant_accelerometer_bias_is_removed_at_each_stance() {
        let (t, g, mut a, st, x) = walk(5, 1.2);
        for v in a.iter_mut() {
            v[1] += 0.05;
        }
        let out = run(&t, &g, &a, &st, &st, &StrideParams::default()).unwrap();
        let end = t.len() - 1;
        assert!((out[end].pos_m[0] - x[end]).abs() < 0.02);
        // Without ZUPTs 0.05 m/s² over 6 s would be 0.9 m sideways.
        assert!(out[end].pos_m[1].abs() < 0.05, "{}", out[end].pos_m[1]);
    }

    #[test]
    fn no_stance_is_an_error() {
        let (t, g, a, _, _) = walk(2, 1.0);
        let none = vec![false; t.len()];
        let e = run(&t, &g, &a, &none, &none, &StrideParams::default()).unwrap_err();
        assert!(e.to_string().contains("no stance"));
    }

    #[test]
    fn streaming_in_chunks_with_a_state_round_trip_equals_one_run() {
        // 75 strides of 1 s: two segments close inside (SEGMENT_S = 30 s).
        let (t, g, mut a, st, _) = walk(75, 1.0);
        for (k, v) in a.iter_mut().enumerate() {
            v[1] += 0.02 * (k as f64 * 0.37).sin();
        }
        let p = StrideParams::default();
        let straight = run(&t, &g, &a, &st, &st, &p).unwrap();
        let mut out = Vec::new();
        let mut s = StrideIntegrator::new(p).unwrap();
        for (i, c) in (0..t.len()).collect::<Vec<_>>().chunks(997).enumerate() {
            let (lo, hi) = (c[0], c[c.len() - 1] + 1);
            out.extend(
                s.push(&t[lo..hi], &g[lo..hi], &a[lo..hi], &st[lo..hi], &st[lo..hi])
                    .unwrap(),
            );
            if i == 5 {
                let json = serde_json::to_string(&s.state()).unwrap();
                s = StrideIntegrator::new(p).unwrap();
                s.set_state(&serde_json::from_str(&json).unwrap()).unwrap();
            }
        }
        out.extend(s.finish().unwrap());
        assert_eq!(out.len(), straight.len());
        for (x, y) in out.iter().zip(&straight) {
            assert_eq!(x.pos_m, y.pos_m);
            assert_eq!(x.quat, y.quat);
        }
        // Continuous across the segment boundaries (stance holds the position).
        for k in 1..t.len() {
            let d = quat::vnorm(&quat::vsub(&straight[k].pos_m, &straight[k - 1].pos_m));
            assert!(d < 0.02, "jump {d} at {k}");
        }
    }

    #[test]
    fn small_angle_series_matches_the_exact_rotation() {
        for r in [
            [0.0, 0.0, 0.0],
            [1e-9, 0.0, 0.0],
            [0.03, -0.05, 0.07],
            [0.0, 0.0999, 0.0],
        ] {
            let (a, b) = (rotvec_quat(&r), quat::from_rotvec(&r));
            for j in 0..4 {
                assert!((a[j] - b[j]).abs() < 1e-15, "{r:?}: {a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn time_going_back_is_an_error() {
        let (t, g, a, st, _) = walk(2, 1.0);
        let mut s = StrideIntegrator::new(StrideParams::default()).unwrap();
        s.push(&t[..100], &g[..100], &a[..100], &st[..100], &st[..100])
            .unwrap();
        let e = s
            .push(&t[50..60], &g[50..60], &a[50..60], &st[50..60], &st[50..60])
            .unwrap_err();
        assert!(e.to_string().contains("time must increase"));
    }
}
