//! Offline smoother: the kinetrack filter run forward, then a Rauch–Tung–Striebel pass
//! backward over its error state, so every sample's orientation and bias use the whole
//! recording. Between two Kalman steps the forward filter's per-sample strapdown trajectory is
//! kept and shifted by the smoothed corrections at both block ends, interpolated in time.
//! The smoothed covariance gives the inclination uncertainty.

use super::kf_math::{self as km, V9};
use super::kinetrack_filter::{advance, KinetrackFilter};
use super::kinetrack_params::Params;
use super::kinetrack_state::{Outputs, StepRecord};
use crate::error::{Error, Result};
use crate::quat::{self, Quat, Vec3};

/// Smoothed orientation, bias, rest flag and inclination uncertainty, one row per sample.
pub fn smooth(
    params: &Params,
    time_s: &[f64],
    gyr_rad_s: &[Vec3],
    acc_m_s2: &[Vec3],
) -> Result<Outputs> {
    // The forward pass runs without the output advance; the smoothed trajectory is advanced
    // afterwards with the *next* sample's rate (offline, the future is available).
    let latency_s = params.latency_s;
    let mut filter = KinetrackFilter::new(Params {
        latency_s: 0.0,
        ..*params
    })?;
    let mut steps: Vec<StepRecord> = Vec::with_capacity(time_s.len() / 4 + 1);
    let mut out = filter.run_recording(time_s, gyr_rad_s, acc_m_s2, Some(&mut steps))?;
    if steps.is_empty() {
        return Ok(out);
    }
    let m = steps.len();
    // Smoothed full states at each Kalman step (after its update).
    let mut q_s: Vec<Quat> = vec![quat::IDENTITY; m];
    let mut b_s: Vec<Vec3> = vec![[0.0; 3]; m];
    let mut std_s: Vec<f64> = vec![0.0; m];
    let last = &steps[m - 1];
    q_s[m - 1] = last.quat_filt;
    b_s[m - 1] = last.bias_filt;
    let mut v_next = last.vel_filt;
    let mut r_next = last.lever_filt;
    let mut p_next = last.cov_filt;
    std_s[m - 1] = incl_std(&p_next);
    for k in (0..m - 1).rev() {
        let cur = &steps[k];
        let nxt = &steps[k + 1];
        let p_pred_inv = inverse_with_jitter(&nxt.cov_pred).ok_or_else(|| {
            Error::value(format!(
                "smoother: predicted covariance at step {} is not positive definite",
                k + 1
            ))
        })?;
        // C = P_f Φᵀ P_p⁻¹
        let c = km::mul(&km::mul_t(&cur.cov_filt, &nxt.phi), &p_pred_inv);
        // Smoothed-minus-predicted error at k+1 (earth-frame rotation vector, bias, velocity).
        let dq = quat::mul(&q_s[k + 1], &quat::conj(&nxt.quat_pred));
        let r = quat::to_rotvec(&dq);
        let mut diff: V9 = [0.0; km::N];
        for i in 0..3 {
            diff[i] = r[i];
            diff[3 + i] = b_s[k + 1][i] - nxt.bias_pred[i];
            diff[6 + i] = v_next[i] - nxt.vel_pred[i];
            diff[9 + i] = r_next[i] - nxt.lever_pred[i];
        }
        let dx = km::mat_vec(&c, &diff);
        q_s[k] = quat::normalize(&quat::mul(
            &quat::from_rotvec(&[dx[0], dx[1], dx[2]]),
            &cur.quat_filt,
        ));
        for i in 0..3 {
            b_s[k][i] = cur.bias_filt[i] + dx[3 + i];
            v_next[i] = cur.vel_filt[i] + dx[6 + i];
            r_next[i] = cur.lever_filt[i] + dx[9 + i];
        }
        // P_s = P_f + C (P_s' − P_p') Cᵀ
        let d = km::sub(&p_next, &nxt.cov_pred);
        let mut p = km::add(&cur.cov_filt, &km::mul_t(&km::mul(&c, &d), &c));
        km::symmetrize(&mut p);
        std_s[k] = incl_std(&p);
        p_next = p;
    }

    // Per-sample output: shift the forward trajectory of each block by corrections interpolated
    // between its two ends. Samples before the first step keep the correction of the first step.
    let n = time_s.len();
    let mut start = 0usize;
    let mut corr_start: Vec3 =
        quat::to_rotvec(&quat::mul(&q_s[0], &quat::conj(&steps[0].quat_pred)));
    let mut t_start = time_s[0];
    let mut b_start = b_s[0];
    let mut std_start = std_s[0];
    for k in 0..m {
        let st = &steps[k];
        let end = st.sample;
        let corr_end = quat::to_rotvec(&quat::mul(&q_s[k], &quat::conj(&st.quat_pred)));
        let t_end = time_s[end];
        let span = (t_end - t_start).max(f64::MIN_POSITIVE);
        for i in start..=end {
            let a = if k == 0 {
                1.0
            } else {
                ((time_s[i] - t_start) / span).clamp(0.0, 1.0)
            };
            let mut c = [0.0; 3];
            let mut bb = [0.0; 3];
            for j in 0..3 {
                c[j] = corr_start[j] + a * (corr_end[j] - corr_start[j]);
                bb[j] = b_start[j] + a * (b_s[k][j] - b_start[j]);
            }
            out.quat[i] = quat::normalize(&quat::mul(&small_rotation(&c), &out.quat[i]));
            out.gyr_bias_rad_s[i] = bb;
            out.inclination_std_rad[i] = std_start + a * (std_s[k] - std_start);
        }
        // The next block starts from the filtered state, whose smoothed correction is this one.
        corr_start = quat::to_rotvec(&quat::mul(&q_s[k], &quat::conj(&st.quat_filt)));
        t_start = t_end;
        b_start = b_s[k];
        std_start = std_s[k];
        start = end + 1;
    }
    // Samples after the last step (a partial block): forward values are already the best.
    for i in start..n {
        out.quat[i] = quat::normalize(&quat::mul(&quat::from_rotvec(&corr_start), &out.quat[i]));
    }
    if latency_s > 0.0 {
        for i in 0..n {
            let j = (i + 1).min(n - 1);
            let w = quat::vsub(&gyr_rad_s[j], &out.gyr_bias_rad_s[i]);
            out.quat[i] = advance(&out.quat[i], &w, latency_s);
        }
    }
    Ok(out)
}

/// Rounding can leave a nearly singular covariance just short of positive definite; a jitter
/// of 1e-12 of its trace on the diagonal restores it without changing the result measurably.
fn inverse_with_jitter(p: &km::M9) -> Option<km::M9> {
    if let Some(inv) = km::spd_inverse(p) {
        return Some(inv);
    }
    let trace: f64 = (0..km::N).map(|i| p[i][i]).sum();
    let mut q = *p;
    for (i, row) in q.iter_mut().enumerate() {
        row[i] += 1e-12 * trace.max(f64::MIN_POSITIVE);
    }
    km::spd_inverse(&q)
}

fn incl_std(p: &km::M9) -> f64 {
    (p[0][0] + p[1][1]).max(0.0).sqrt()
}

/// Quaternion of a rotation vector; the series is used for the small corrections of the
/// per-sample pass (error below 1e-9 rad under 0.02 rad), the exact form beyond.
#[inline]
fn small_rotation(r: &Vec3) -> Quat {
    let a2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    if a2 < 4e-4 {
        [1.0 - a2 / 8.0, 0.5 * r[0], 0.5 * r[1], 0.5 * r[2]]
    } else {
        quat::from_rotvec(r)
    }
}
