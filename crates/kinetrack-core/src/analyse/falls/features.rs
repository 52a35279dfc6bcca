//! The features of one fall candidate, computed from the samples around its impact peak.
//! Time-weighted (`analyse::features`), so irregular sampling gives the values of a regular
//! stream; |a| is capped where a device may clip, so a clipped impact gives the same features.

use super::params::Params;
use crate::analyse::features::{angle, mean3, mean_std, norm, span, weight};
use crate::GRAVITY_M_S2;

/// What each candidate is described by. The first fifteen are the original set; the rest
/// (from `free_fall_time_s`) describe the fall as a sequence — a drop, an impact, then the
/// trunk at rest and horizontal — and are referenced to the |a| the device itself read at
/// rest before the event, so an accelerometer off by a few per cent (an uncalibrated board)
/// shifts them less than the absolute |a| features. A model uses any subset, by name.
pub const FEATURE_NAMES: [&str; 21] = [
    "peak_acc_capped_m_s2",
    "high_acc_time_s",
    "min_acc_pre_m_s2",
    "fall_speed_m_s",
    "orientation_change_rad",
    "post_acc_std_m_s2",
    "post_gyr_mean_rad_s",
    "peak_gyr_rad_s",
    "pre_acc_std_m_s2",
    "rotation_rad",
    "post_acc_mean_m_s2",
    "pre_gyr_mean_rad_s",
    "peak_count",
    "pre_tilt_rad",
    "post_tilt_rad",
    "free_fall_time_s",
    "rel_fall_speed_m_s",
    "tilt_change_rad",
    "end_tilt_rad",
    "horizontal_fraction",
    "rest_onset_s",
];
pub const N_FEATURES: usize = FEATURE_NAMES.len();

/// The candidate's features from the samples around its peak at `peak_t` (see FEATURE_NAMES).
/// `upright`: the sensor's learned upright direction; without one the pre-fall posture counts
/// as upright (pre_tilt 0, post_tilt = orientation change).
pub fn features_at(
    t: &[f64],
    acc: &[[f64; 3]],
    gyr: &[[f64; 3]],
    peak_t: f64,
    upright: Option<[f64; 3]>,
    p: &Params,
) -> [f64; N_FEATURES] {
    let am = |i: usize| norm(&acc[i]);
    let gm = |i: usize| norm(&gyr[i]);
    let w = |i: usize| weight(t, i, p.max_dt_s);
    let win = |a: f64, b: f64| span(t, peak_t + a, peak_t + b);
    let maxof =
        |f: &dyn Fn(usize) -> f64, (lo, hi): (usize, usize)| (lo..hi).map(f).fold(0.0, f64::max);

    let peak_acc = maxof(&am, win(-0.5, 0.5 + 1e-9)).min(p.acc_cap_m_s2);
    let (lo, hi) = win(-1.0, 1.0);
    let high_time: f64 = (lo..hi).filter(|&i| am(i) >= p.high_acc_m_s2).map(w).sum();
    let peak_gyr = maxof(&gm, (lo, hi));
    let rotation: f64 = (lo..hi).map(|i| gm(i) * w(i)).sum();
    let (lo, hi) = win(-1.0, 0.0);
    let min_pre = if hi > lo {
        (lo..hi).map(am).fold(f64::INFINITY, f64::min)
    } else {
        peak_acc
    };

    // One-sided CUSUM of (g − |a|): the speed gained while the body is less than fully supported.
    let (lo, hi) = win(-1.5, 0.2);
    let (mut run, mut fall_speed) = (0.0f64, 0.0f64);
    for i in lo..hi {
        run = (run + (GRAVITY_M_S2 - am(i)) * w(i)).max(0.0);
        fall_speed = fall_speed.max(run);
    }

    let pre = win(-p.pre_s, -1.0);
    let post = win(1.0, p.post_s);
    let mean_dir = |(lo, hi): (usize, usize)| {
        if hi > lo {
            mean3(t, acc, lo, hi, p.max_dt_s)
        } else {
            let i = lo.min(t.len() - 1);
            acc[i]
        }
    };
    let (pre_dir, post_dir) = (mean_dir(pre), mean_dir(post));
    let orientation_change = angle(&pre_dir, &post_dir);
    let up = upright.unwrap_or(pre_dir);
    let (pre_tilt, post_tilt) = (angle(&pre_dir, &up), angle(&post_dir, &up));
    let (post_mean, post_std) = mean_std(t, am, post.0, post.1, p.max_dt_s);
    let post_gyr = mean_std(t, gm, post.0, post.1, p.max_dt_s).0;
    let pre_std = mean_std(t, am, pre.0, pre.1, p.max_dt_s).1;
    let pre_gyr = mean_std(t, gm, pre.0, pre.1, p.max_dt_s).0;

    // Upward trigger crossings in the whole context: rhythmic (running, jumping) vs one impact.
    let (lo, hi) = win(-p.pre_s, p.post_s);
    let mut count = 0.0;
    for i in lo.max(1)..hi {
        if am(i) >= p.trigger_m_s2 && am(i - 1) < p.trigger_m_s2 {
            count += 1.0;
        }
    }
    // --- the fall as a sequence (drop, impact, rest, horizontal), self-referenced ---
    // The device's own reading of 1 g: mean |a| before the event (walking or still).
    let g_ref = {
        let (m, _) = mean_std(t, am, pre.0, pre.1, p.max_dt_s);
        if pre.1 > pre.0 && m > 0.5 * GRAVITY_M_S2 {
            m
        } else {
            GRAVITY_M_S2
        }
    };
    let (lo, hi) = win(-1.5, 0.2);
    let free_fall_time: f64 = (lo..hi)
        .filter(|&i| am(i) < p.free_fall_fraction * g_ref)
        .map(w)
        .sum();
    let (mut run, mut rel_speed) = (0.0f64, 0.0f64);
    for i in lo..hi {
        run = (run + (g_ref - am(i)) * w(i)).max(0.0);
        rel_speed = rel_speed.max(run);
    }
    let end = win(p.post_s - p.end_window_s, p.post_s + 1e-9);
    let end_tilt = angle(&mean_dir(end), &up);
    let (lo, hi) = post;
    let (mut horiz, mut tot) = (0.0, 0.0);
    for i in lo..hi {
        tot += w(i);
        if angle(&acc[i], &up) > p.horizontal_angle_rad {
            horiz += w(i);
        }
    }
    let horizontal_fraction = if tot > 0.0 { horiz / tot } else { 0.0 };
    // Rest onset: the first time after the impact from which the trunk stays still (|ω| and
    // the |a| deviation from the device's 1 g small) for rest_min_s; post_s if never.
    let (lo, hi) = win(0.2, p.post_s + 1e-9);
    let still = |i: usize| gm(i) < p.rest_gyr_rad_s && (am(i) - g_ref).abs() < p.rest_acc_m_s2;
    let mut rest_onset = p.post_s;
    let mut since: Option<f64> = None;
    for i in lo..hi {
        if still(i) {
            let s0 = *since.get_or_insert(t[i]);
            if t[i] - s0 >= p.rest_min_s {
                rest_onset = s0 - peak_t;
                break;
            }
        } else {
            since = None;
        }
    }
    [
        peak_acc,
        high_time,
        min_pre,
        fall_speed,
        orientation_change,
        post_std,
        post_gyr,
        peak_gyr,
        pre_std,
        rotation,
        post_mean,
        pre_gyr,
        count,
        pre_tilt,
        post_tilt,
        free_fall_time,
        rel_speed,
        post_tilt - pre_tilt,
        end_tilt,
        horizontal_fraction,
        rest_onset,
    ]
}
