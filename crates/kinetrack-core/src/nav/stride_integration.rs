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
            tilt_window_s: 1.5,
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

/// Length after which a segment is closed at the next sample inside a stance, s. Memory is one
/// segment; the tilt window does not reach across segments.
pub const SEGMENT_S: f64 = 30.0;

/// A pushed chunk shorter than this is checked with the buffered samples before it, s.
pub const CHECK_WINDOW_S: f64 = 2.0;

#[path = "stride_integrate.rs"]
mod integrate;
#[path = "stride_segments.rs"]
mod segments;

use segments::{close_rest, close_segments, Cols};
pub use segments::{Anchor, StrideIntegrator, StrideState};

#[cfg(test)]
#[path = "stride_integration_tests.rs"]
mod tests;
