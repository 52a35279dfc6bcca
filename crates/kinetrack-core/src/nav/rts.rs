//! Rauch–Tung–Striebel smoothing of the ZUPT filter, and the batch entry point.
//!
//! The filter resets its error state after each correction, so each posterior nominal state has
//! a zero-mean error with covariance `P⁺ₖ`. Relative to the *prior* nominal at k+1 the smoothed
//! error is `eₖ₊₁ + δₖ₊₁` (δ: the correction the filter injected), giving the backward pass
//! `eₖ = Cₖ (eₖ₊₁ + δₖ₊₁)`, `Cₖ = P⁺ₖ Fₖᵀ (P⁻ₖ₊₁)⁻¹`, from `e_N = 0`; the smoothed state is the
//! filtered one corrected by `eₖ`.
//!
//! Memory and latency are bounded by smoothing in segments: once a segment is longer than
//! `SEGMENT_S`, it is closed at the next sample inside a stance (where the zero-velocity updates
//! pin the state, so what follows barely informs what went before) and smoothed. Latency: up to
//! `SEGMENT_S` plus one stride.

use crate::error::{Error, Result};
use crate::nav::checks;
use crate::nav::zupt_eskf::{corrected, EskfParams, Output, StepRecord, ZuptEskf};
use crate::orient::kf_math as km;
use crate::quat::Vec3;

/// Length after which a smoothing segment is closed at the next stance, s.
pub const SEGMENT_S: f64 = 60.0;

/// Filter (and optionally smooth) a whole trial given stance flags. The initial level and gyro
/// bias come from the first stance run (the trial must start still).
pub fn run(
    time_s: &[f64],
    gyr: &[Vec3],
    acc: &[Vec3],
    stance: &[bool],
    still: &[bool],
    params: &EskfParams,
    smooth: bool,
) -> Result<Vec<Output>> {
    checks::imu(time_s, gyr, acc)?;
    crate::error::check::same_len("time_s", time_s.len(), "stance", stance.len())?;
    crate::error::check::same_len("time_s", time_s.len(), "still", still.len())?;
    if !stance.iter().any(|s| *s) {
        return Err(Error::value(
            "no stance phase detected: zero-velocity navigation needs the foot to be still at \
             times (is this a foot-mounted walk?)",
        ));
    }
    let (acc0, bias0) = initial_level(gyr, acc, stance, still);
    let mut filt = ZuptEskf::new(*params, &acc0, &bias0)?;
    let n = time_s.len();
    let mut outs = Vec::with_capacity(n);
    let mut recs: Vec<StepRecord> = Vec::new();
    let mut seg_start = 0usize;
    for k in 0..n {
        let (o, rec) = filt.update(time_s[k], &gyr[k], &acc[k], stance[k], still[k])?;
        outs.push(o);
        if !smooth {
            continue;
        }
        if let Some(r) = rec {
            recs.push(r);
        }
        if k > 0 && stance[k] && stance[k - 1] && time_s[k] - time_s[seg_start] >= SEGMENT_S {
            smooth_outputs(&mut outs[seg_start..=k], &recs)?;
            recs.clear();
            seg_start = k;
        }
    }
    if smooth {
        smooth_outputs(&mut outs[seg_start..], &recs)?;
    }
    Ok(outs)
}

/// Level from the mean specific force over the first stance run; the initial gyro bias is that
/// run's mean rate only if the sensor was truly still then, else zero (a calibrated gyro).
pub(crate) fn initial_level(
    gyr: &[Vec3],
    acc: &[Vec3],
    stance: &[bool],
    still: &[bool],
) -> (Vec3, Vec3) {
    let start = stance.iter().position(|s| *s).unwrap_or(0);
    let end = stance[start..]
        .iter()
        .position(|s| !*s)
        .map_or(stance.len(), |e| start + e);
    let m = (end - start).max(1) as f64;
    let mut a = [0.0; 3];
    let mut g = [0.0; 3];
    for k in start..end.max(start + 1) {
        for j in 0..3 {
            a[j] += acc[k][j] / m;
            g[j] += gyr[k][j] / m;
        }
    }
    let all_still = still[start..end.max(start + 1)].iter().all(|s| *s);
    (a, if all_still { g } else { [0.0; 3] })
}

/// Solve `A x = b` for a symmetric positive-definite `A` (Cholesky); `None` if it is not.
fn cholesky_solve(a: &km::M9, b: &km::V9) -> Option<km::V9> {
    const N: usize = km::N;
    let l = km::cholesky(a)?;
    let mut y = [0.0; N];
    for i in 0..N {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = [0.0; N];
    for i in (0..N).rev() {
        let mut s = y[i];
        for k in i + 1..N {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    Some(x)
}

/// Backward pass over the step records (`recs[k]` is the step k → k+1).
pub fn smooth_outputs(outs: &mut [Output], recs: &[StepRecord]) -> Result<()> {
    if recs.len() + 1 != outs.len() {
        return Err(Error::shape(format!(
            "smoother needs one step record per step: {} outputs, {} records",
            outs.len(),
            recs.len()
        )));
    }
    let mut e = [0.0; km::N];
    for k in (0..recs.len()).rev() {
        let r = &recs[k];
        let mut rhs = e;
        for j in 0..km::N {
            rhs[j] += r.dx[j];
        }
        // eₖ = P⁺ Fᵀ (P⁻)⁻¹ rhs, evaluated right to left: one Cholesky solve instead of a gain
        // matrix (≈ 10× fewer operations per step).
        let y = cholesky_solve(&r.p_prior, &rhs).ok_or_else(|| {
            Error::value(format!(
                "prior covariance at step {k} is not positive definite"
            ))
        })?;
        let mut z = [0.0; km::N];
        for i in 0..km::N {
            for j in 0..km::N {
                let fji = r.f[j][i];
                if fji != 0.0 {
                    z[i] += fji * y[j];
                }
            }
        }
        e = km::mat_vec(&r.p_post, &z);
        outs[k] = corrected(&outs[k], &e);
    }
    Ok(())
}
