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
//! Samples before the first and after the last stance are treated as still (velocity zero): a
//! trial cut mid-stride loses that stride's distance, which `unanchored_s` measures for the caller.
//! Streaming (`StrideIntegrator`): a segment is closed and emitted at the first stance sample
//! after `SEGMENT_S` = 30 s, so the latency is up to 30 s plus one stride (the method itself needs
//! only one stride plus `tilt_window_s`; emitting per stride is not implemented). `run` is the
//! same segment rule over the whole trial; each pushed chunk gets `run`'s input checks first, and
//! a failed push leaves the state untouched.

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
/// of the run time. Always inlined: as a call it doubled `run`'s time (measured, 4k–23k samples).
#[inline(always)]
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

/// Integrate a whole trial stride by stride given stance and stillness flags: the streaming
/// integrator's segment rule (`close_segments`) over everything at once, without copying it.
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
    let c = Cols {
        time_s,
        gyr,
        acc,
        stance,
        still,
    };
    let mut out = Vec::with_capacity(time_s.len());
    let mut anchor = None;
    let seg = close_segments(&c, 0, 0, &mut anchor, params, &mut out)?;
    close_rest(&c, seg, &anchor, params, &mut out)?;
    Ok(out)
}

/// Seconds from the trial's start to its first stance sample and from its last stance sample to
/// its end (`None` without stance). Integration treats both stretches as still, so a trial
/// that starts or ends mid-stride loses that stride's distance; callers report it.
pub fn unanchored_s(time_s: &[f64], stance: &[bool]) -> Option<(f64, f64)> {
    let first = stance.iter().position(|s| *s)?;
    let last = stance.iter().rposition(|s| *s)?;
    Some((
        time_s[first] - time_s[0],
        time_s[time_s.len() - 1] - time_s[last],
    ))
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

/// A pushed chunk shorter than this is checked with the buffered samples before it, s.
pub const CHECK_WINDOW_S: f64 = 2.0;

/// Where the previous segment ended (inside a stance: velocity zero). Its sample stays the first
/// buffered one: the next segment starts from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Anchor {
    pub quat: Quat,
    pub pos_m: Vec3,
    /// Fixed by the first segment's first stance.
    pub gyr_bias_rad_s: Vec3,
}

/// Running state: the anchor (once a segment has closed) and the samples of the open segment,
/// the anchor's own sample first.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrideState {
    pub anchor: Option<Anchor>,
    pub time_s: Vec<f64>,
    pub gyr_rad_s: Vec<Vec3>,
    pub acc_m_s2: Vec<Vec3>,
    pub stance: Vec<bool>,
    pub still: Vec<bool>,
}

/// The columns of a run of samples.
impl StrideState {
    fn cols(&self) -> Cols<'_> {
        Cols {
            time_s: &self.time_s,
            gyr: &self.gyr_rad_s,
            acc: &self.acc_m_s2,
            stance: &self.stance,
            still: &self.still,
        }
    }
}

struct Cols<'a> {
    time_s: &'a [f64],
    gyr: &'a [Vec3],
    acc: &'a [Vec3],
    stance: &'a [bool],
    still: &'a [bool],
}

/// Close, in order, every segment of `c` that ends at or after sample `scan_from`; the open
/// segment starts at `seg` (the anchor's sample if `anchor` is set). A segment closes at the first
/// sample that follows a stance sample inside the same stance, once it spans `SEGMENT_S`; at
/// least two samples besides the anchor. Appends the closed segments' samples (not the anchor's,
/// emitted with the segment before) to `out`; returns where the open segment now starts. On error
/// (only the first segment of a trial can fail: its level) `out` and `anchor` are as before.
fn close_segments(
    c: &Cols,
    mut seg: usize,
    scan_from: usize,
    anchor: &mut Option<Anchor>,
    params: &StrideParams,
    out: &mut Vec<Output>,
) -> Result<usize> {
    let n = c.time_s.len();
    let mut k = scan_from.max(seg + usize::from(anchor.is_some()) + 1);
    while k < n {
        if c.stance[k] && c.stance[k - 1] && c.time_s[k] - c.time_s[seg] >= SEGMENT_S {
            integrate_segment(c, seg, k + 1, anchor, params, out)?;
            seg = k;
            k = seg + 2;
        } else {
            k += 1;
        }
    }
    Ok(seg)
}

/// Integrate the open segment `seg..` to the end of `c` (the end of the trial).
fn close_rest(
    c: &Cols,
    seg: usize,
    anchor: &Option<Anchor>,
    params: &StrideParams,
    out: &mut Vec<Output>,
) -> Result<()> {
    if c.time_s.len() <= seg + usize::from(anchor.is_some()) {
        return Ok(());
    }
    let mut a = anchor.clone();
    integrate_segment(c, seg, c.time_s.len(), &mut a, params, out)
}

/// Samples `lo..hi` as one segment starting from `anchor` (its sample is `lo`) or, without one,
/// levelled at its first stance; `anchor` becomes the segment's last sample.
fn integrate_segment(
    c: &Cols,
    lo: usize,
    hi: usize,
    anchor: &mut Option<Anchor>,
    params: &StrideParams,
    out: &mut Vec<Output>,
) -> Result<()> {
    let (q0, p0, bias) = match anchor {
        Some(an) => (an.quat, an.pos_m, an.gyr_bias_rad_s),
        None => {
            let (q0, bias) = first_level(
                &c.gyr[lo..hi],
                &c.acc[lo..hi],
                &c.stance[lo..hi],
                &c.still[lo..hi],
            )?;
            (q0, [0.0; 3], bias)
        }
    };
    // With an anchor, a row of `out` (if there is one) is the anchor's own, emitted with the
    // segment before: integrate over it and put it back, rather than shift the new segment's
    // rows to drop its first (that was 13 % of `run`'s time on a 113 s walk).
    let kept = if anchor.is_some() { out.pop() } else { None };
    let base = out.len();
    // The anchor closed its segment inside a stance, so it counts as stance here too.
    integrate(
        &c.time_s[lo..hi],
        &c.gyr[lo..hi],
        &c.acc[lo..hi],
        &c.stance[lo..hi],
        q0,
        p0,
        bias,
        params,
        out,
    );
    let last = out[out.len() - 1];
    match kept {
        Some(row) => out[base] = row,
        None if anchor.is_some() => {
            out.remove(base);
        }
        None => {}
    }
    *anchor = Some(Anchor {
        quat: last.quat,
        pos_m: last.pos_m,
        gyr_bias_rad_s: bias,
    });
    Ok(())
}

/// Streaming stride-wise integration. Samples come out once their segment is closed (at a
/// stance after `SEGMENT_S`) or at `finish`; `state`/`set_state` save and restore it, and
/// resuming equals running straight through. A chunk that fails its checks leaves the state as
/// it was.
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
        if s.anchor.is_some() && !s.stance.first().copied().unwrap_or(false) {
            return Err(Error::state(
                "stride state: an anchor needs its own sample, in stance, first in the buffer",
            ));
        }
        self.st = s.clone();
        Ok(())
    }

    /// The checks `run` makes on a whole trial (`nav::checks::imu`), on this chunk and its
    /// continuity with what came before. A chunk shorter than `CHECK_WINDOW_S` is checked together
    /// with the buffered samples of the `CHECK_WINDOW_S` before its end: the accelerometer-unit
    /// check is a mean magnitude, which one swing sample alone can fail in m/s².
    fn check_chunk(
        &self,
        time_s: &[f64],
        gyr: &[Vec3],
        acc: &[Vec3],
        stance: &[bool],
        still: &[bool],
    ) -> Result<()> {
        check::same_len("time_s", time_s.len(), "gyr_rad_s", gyr.len())?;
        check::same_len("time_s", time_s.len(), "acc_m_s2", acc.len())?;
        check::same_len("time_s", time_s.len(), "stance", stance.len())?;
        check::same_len("time_s", time_s.len(), "still", still.len())?;
        let n = time_s.len();
        if n == 0 {
            return Ok(());
        }
        let b = &self.st;
        if let Some(&t0) = b.time_s.last() {
            if !(time_s[0] > t0) {
                return Err(Error::time(format!(
                    "time goes backwards or repeats at the start of this chunk: {t0} s (the last \
                     sample before it) then {} s",
                    time_s[0]
                )));
            }
        }
        let short = !(time_s[n - 1] - time_s[0] >= CHECK_WINDOW_S);
        match b.time_s.len() {
            m if short && m > 0 => {
                let from = b
                    .time_s
                    .partition_point(|t| *t < time_s[n - 1] - CHECK_WINDOW_S)
                    .min(m - 1);
                let t: Vec<f64> = b.time_s[from..].iter().chain(time_s).copied().collect();
                let g: Vec<Vec3> = b.gyr_rad_s[from..].iter().chain(gyr).copied().collect();
                let a: Vec<Vec3> = b.acc_m_s2[from..].iter().chain(acc).copied().collect();
                checks::imu(&t, &g, &a)
            }
            _ if n == 1 => {
                check::increasing_time(time_s)?;
                // As two samples 1 s apart: the unit checks of a trial made of this sample.
                checks::imu(&[time_s[0], time_s[0] + 1.0], &[gyr[0]; 2], &[acc[0]; 2])
            }
            _ => checks::imu(time_s, gyr, acc),
        }
    }

    /// Append samples; returns the outputs of every segment closed by them. On error nothing is
    /// emitted and the state is as before the call.
    pub fn push(
        &mut self,
        time_s: &[f64],
        gyr: &[Vec3],
        acc: &[Vec3],
        stance: &[bool],
        still: &[bool],
    ) -> Result<Vec<Output>> {
        self.check_chunk(time_s, gyr, acc, stance, still)?;
        let b = &mut self.st;
        let n0 = b.time_s.len();
        b.time_s.extend_from_slice(time_s);
        b.gyr_rad_s.extend_from_slice(gyr);
        b.acc_m_s2.extend_from_slice(acc);
        b.stance.extend_from_slice(stance);
        b.still.extend_from_slice(still);
        // Field by field (not `b.cols()`): the anchor is borrowed mutably beside the columns.
        let c = Cols {
            time_s: &b.time_s,
            gyr: &b.gyr_rad_s,
            acc: &b.acc_m_s2,
            stance: &b.stance,
            still: &b.still,
        };
        let mut out = Vec::new();
        match close_segments(&c, 0, n0, &mut b.anchor, &self.params, &mut out) {
            Ok(seg) => {
                // Keep the open segment, its anchor sample first.
                b.time_s.drain(..seg);
                b.gyr_rad_s.drain(..seg);
                b.acc_m_s2.drain(..seg);
                b.stance.drain(..seg);
                b.still.drain(..seg);
                Ok(out)
            }
            Err(e) => {
                b.time_s.truncate(n0);
                b.gyr_rad_s.truncate(n0);
                b.acc_m_s2.truncate(n0);
                b.stance.truncate(n0);
                b.still.truncate(n0);
                Err(e)
            }
        }
    }

    /// Integrate what is buffered (the end of the trial). On error the state is kept.
    pub fn finish(&mut self) -> Result<Vec<Output>> {
        let b = &self.st;
        let c = b.cols();
        let mut out = Vec::new();
        close_rest(&c, 0, &b.anchor, &self.params, &mut out)?;
        self.st = StrideState::default();
        Ok(out)
    }
}

/// One segment, appended to `out`: sample 0 has orientation `q0` and position `p0`. Works in
/// place in the output rows (one allocation per trial; large temporaries cost page faults).
#[allow(clippy::too_many_arguments)]
/// Samples between renormalisations of the strapdown attitude.
const RENORM_EVERY: usize = 16;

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
    // The product of unit quaternions stays unit to rounding (≈1e-16 a step), so the norm is
    // restored every RENORM_EVERY samples rather than each one: the loop is a serial chain, and
    // a normalisation (square root, division) per sample was most of its latency.
    let mut q = q0;
    for k in s0 + 1..n {
        q = quat::mul(&q, &rotvec_quat(&step(k, 1.0)));
        if k % RENORM_EVERY == 0 {
            q = quat::normalize(&q);
        }
        out[base + k].quat = q;
    }
    let mut q = q0;
    for k in (1..=s0).rev() {
        q = quat::mul(&q, &rotvec_quat(&step(k, -1.0)));
        if k % RENORM_EVERY == 0 {
            q = quat::normalize(&q);
        }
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
            // A unit correction times a unit attitude: unit to rounding (applied once, not
            // accumulated), so no normalisation.
            o[k].quat = quat::mul(&rotvec_quat(&c), &o[k].quat);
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
    // 3. Position, swing by swing while the swing is in cache: the velocity is zero outside
    // swings (stance, and before the first / after the last stance), so the position only
    // moves in them and is carried through each stance.
    let mut weight: Vec<f64> = Vec::new();
    let mut p = p0;
    let mut done = 0usize; // samples [0, done) have their position
    for w in runs.windows(2) {
        let (a, b) = (w[0].1 - 1, w[1].0);
        for k in done..=a {
            o[k].pos_m = p;
        }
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
            let dt = time_s[k] - time_s[k - 1];
            for j in 0..3 {
                p[j] += 0.5 * (o[k - 1].vel_m_s[j] + o[k].vel_m_s[j]) * dt;
            }
            o[k].pos_m = p;
        }
        done = b + 1;
    }
    for k in done..n {
        o[k].pos_m = p;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 200 Hz, still 1 s, then `strides` of 0.6 s swing with a smooth forward velocity bump of
    /// `len` m, 0.4 s stance; sensor level (no rotation).
    type Walk = (Vec<f64>, Vec<Vec3>, Vec<Vec3>, Vec<bool>, Vec<f64>);

    fn walk(strides: usize, len: f64) -> Walk {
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
        assert!(e.to_string().contains("time goes backwards"), "{e}");
    }

    /// A 47 s walk with a small lateral accelerometer disturbance (so segments differ).
    fn long_walk() -> (Vec<f64>, Vec<Vec3>, Vec<Vec3>, Vec<bool>) {
        let (t, g, mut a, st, _) = walk(45, 1.0);
        for (k, v) in a.iter_mut().enumerate() {
            v[1] += 0.02 * (k as f64 * 0.37).sin();
        }
        (t, g, a, st)
    }

    fn push_all(
        s: &mut StrideIntegrator,
        t: &[f64],
        g: &[Vec3],
        a: &[Vec3],
        st: &[bool],
    ) -> Result<Vec<Output>> {
        s.push(t, g, a, st, st)
    }

    #[test]
    fn a_failed_push_leaves_the_state_as_it_was_and_loses_nothing() {
        let (t, g, a, st) = long_walk();
        let p = StrideParams::default();
        let straight = run(&t, &g, &a, &st, &st, &p).unwrap();
        let k10 = t.iter().position(|x| *x >= 10.0).unwrap();
        let mut s = StrideIntegrator::new(p).unwrap();
        let mut out = push_all(&mut s, &t[..k10], &g[..k10], &a[..k10], &st[..k10]).unwrap();
        let before = s.state();
        // The rest with a repeated time stamp at 40.3 s: a segment would close at 30 s first.
        let mut bad_t = t[k10..].to_vec();
        let j = bad_t.iter().position(|x| *x >= 40.3).unwrap();
        bad_t[j] = bad_t[j - 1];
        let e = push_all(&mut s, &bad_t, &g[k10..], &a[k10..], &st[k10..]).unwrap_err();
        assert!(e.to_string().contains("time goes backwards"), "{e}");
        assert_eq!(s.state(), before);
        // Units that look wrong, a chunk that does not continue the last one: refused likewise.
        let deg: Vec<Vec3> = g[k10..].iter().map(|v| [v[0], v[1] + 90.0, v[2]]).collect();
        let e = push_all(&mut s, &t[k10..], &deg, &a[k10..], &st[k10..]).unwrap_err();
        assert!(e.to_string().contains("looks like deg/s"), "{e}");
        let in_g: Vec<Vec3> = a[k10..]
            .iter()
            .map(|v| {
                [
                    v[0] / GRAVITY_M_S2,
                    v[1] / GRAVITY_M_S2,
                    v[2] / GRAVITY_M_S2,
                ]
            })
            .collect();
        let e = push_all(&mut s, &t[k10..], &g[k10..], &in_g, &st[k10..]).unwrap_err();
        assert!(e.to_string().contains("g rather than m/s²"), "{e}");
        let e = push_all(
            &mut s,
            &t[k10 - 1..k10],
            &g[k10 - 1..k10],
            &a[k10 - 1..k10],
            &st[k10 - 1..k10],
        )
        .unwrap_err();
        assert!(e.to_string().contains("time goes backwards"), "{e}");
        assert_eq!(s.state(), before);
        out.extend(push_all(&mut s, &t[k10..], &g[k10..], &a[k10..], &st[k10..]).unwrap());
        out.extend(s.finish().unwrap());
        assert_eq!(out, straight);
    }

    #[test]
    fn a_first_segment_that_cannot_be_levelled_leaves_the_state_as_it_was() {
        let (t, g, mut a, st) = long_walk();
        for v in a.iter_mut().take(600) {
            v[2] = 0.4 * GRAVITY_M_S2; // not gravity during the first stance
        }
        let mut s = StrideIntegrator::new(StrideParams::default()).unwrap();
        let k = 200;
        push_all(&mut s, &t[..k], &g[..k], &a[..k], &st[..k]).unwrap();
        let before = s.state();
        let e = push_all(&mut s, &t[k..], &g[k..], &a[k..], &st[k..]).unwrap_err();
        assert!(e.to_string().contains("not gravity"), "{e}");
        assert_eq!(s.state(), before);
    }

    #[test]
    fn resuming_after_a_segment_has_closed_equals_one_run() {
        let (t, g, a, st) = long_walk();
        let p = StrideParams::default();
        let straight = run(&t, &g, &a, &st, &st, &p).unwrap();
        for frac in [0.7, 0.8, 0.95] {
            let k = (frac * t.len() as f64) as usize;
            let mut s = StrideIntegrator::new(p).unwrap();
            let mut out = push_all(&mut s, &t[..k], &g[..k], &a[..k], &st[..k]).unwrap();
            let saved = s.state();
            assert!(
                saved.anchor.is_some() && !out.is_empty(),
                "{frac}: no segment closed before"
            );
            let json = serde_json::to_string(&saved).unwrap();
            let mut r = StrideIntegrator::new(p).unwrap();
            r.set_state(&serde_json::from_str(&json).unwrap()).unwrap();
            out.extend(push_all(&mut r, &t[k..], &g[k..], &a[k..], &st[k..]).unwrap());
            out.extend(r.finish().unwrap());
            assert_eq!(out, straight, "{frac}");
        }
        // One sample at a time: the same (a swing sample with |f| < 3 m/s² is checked with the 2 s
        // before it, as a trial's mean is).
        let mut a = a;
        a[t.iter().position(|x| *x >= 20.3).unwrap()] = [0.5, 0.0, 1.0];
        let straight = run(&t, &g, &a, &st, &st, &p).unwrap();
        let mut s = StrideIntegrator::new(p).unwrap();
        let mut out = Vec::new();
        for k in 0..t.len() {
            out.extend(push_all(&mut s, &t[k..=k], &g[k..=k], &a[k..=k], &st[k..=k]).unwrap());
        }
        out.extend(s.finish().unwrap());
        assert_eq!(out, straight);
    }

    #[test]
    fn a_trial_cut_mid_stride_reports_its_unanchored_ends() {
        let (t, _, _, st, _) = walk(5, 1.2);
        assert_eq!(unanchored_s(&t, &st), Some((0.0, 0.0)));
        // Cut 0.3 s into the first swing (1.0–1.6 s) and 0.2 s into the last one (from 5.0 s;
        // its last stance sample is 4.995 s).
        let lo = t.iter().position(|x| *x >= 1.3).unwrap();
        let hi = t.iter().position(|x| *x >= 5.2).unwrap();
        let (a, b) = unanchored_s(&t[lo..=hi], &st[lo..=hi]).unwrap();
        assert!((a - 0.3).abs() < 1e-9, "{a}");
        assert!((b - 0.205).abs() < 1e-9, "{b}");
        assert_eq!(unanchored_s(&t, &vec![false; t.len()]), None);
    }
}
