//! Stride integration, the arithmetic of one segment: gyro strapdown with the tilt measured
//! at each stance and averaged over ± `tilt_window_s`, the first stance's level and gyro bias,
//! and velocity / position through each swing with the drift removed (module docs:
//! `stride_integration.rs`).

use super::*;

/// Quaternion of a rotation vector. The steps here are small (|r| < 0.1 rad: 20 rad/s at
/// 200 Hz), where the half-angle series to h⁶ agrees with it to rounding (1e-15) and avoids `sin_cos`, a tenth
/// of the run time. Always inlined: as a call it doubled `run`'s time (measured, 4k–23k samples).
#[inline(always)]
pub(super) fn rotvec_quat(r: &Vec3) -> Quat {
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
pub(super) fn tilt_correction(f: &Vec3) -> Vec3 {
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
pub(super) fn window_mean(meas: &[(f64, f64, Vec3)], half_s: f64) -> Vec<(f64, Vec3)> {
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

/// Level and gyro bias from the first stance of the first segment.
pub(super) fn first_level(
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

/// One segment, appended to `out`: sample 0 has orientation `q0` and position `p0`. Works in
/// place in the output rows (one allocation per trial; large temporaries cost page faults).
#[allow(clippy::too_many_arguments)]
/// Samples between renormalisations of the strapdown attitude.
pub(super) const RENORM_EVERY: usize = 16;

pub(super) fn integrate(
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
