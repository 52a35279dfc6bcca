//! Activity recognition (the six HAPT activities and the six postural transitions) from a
//! waist-worn sensor: overlapping windows described by posture (mean specific force, i.e. the
//! gravity direction in the sensor frame), motion intensity and rotation, plus the posture
//! just before and just after the window — a transition is defined by the postures it joins.
//! A tree ensemble (`model.rs`) scores each window; each sample takes the class of the
//! smoothed window probabilities nearest in time. Batch (non-causal: the "after" context).

use serde::{Deserialize, Serialize};

use super::features::{max_min, mean3, mean_std, mean_std3, norm, span};
use super::model::TreeEnsemble;
use crate::error::{check, Error, Result};

pub const FEATURE_NAMES: [&str; 41] = [
    "acc_mean_x_m_s2",
    "acc_mean_y_m_s2",
    "acc_mean_z_m_s2",
    "acc_std_x_m_s2",
    "acc_std_y_m_s2",
    "acc_std_z_m_s2",
    "acc_norm_mean_m_s2",
    "acc_norm_std_m_s2",
    "gyr_mean_x_rad_s",
    "gyr_mean_y_rad_s",
    "gyr_mean_z_rad_s",
    "gyr_std_x_rad_s",
    "gyr_std_y_rad_s",
    "gyr_std_z_rad_s",
    "gyr_norm_mean_rad_s",
    "before_acc_mean_x_m_s2",
    "before_acc_mean_y_m_s2",
    "before_acc_mean_z_m_s2",
    "after_acc_mean_x_m_s2",
    "after_acc_mean_y_m_s2",
    "after_acc_mean_z_m_s2",
    "before_acc_norm_std_m_s2",
    "after_acc_norm_std_m_s2",
    "long_acc_norm_std_m_s2",
    "vertical_acc_std_m_s2",
    "horizontal_acc_std_m_s2",
    "vertical_acc_skew",
    "vertical_acc_p10_m_s2",
    "vertical_acc_p90_m_s2",
    "vertical_crossing_rate_hz",
    "acc_norm_max_m_s2",
    "acc_norm_min_m_s2",
    "gyr_norm_std_rad_s",
    "long_vertical_acc_std_m_s2",
    "long_horizontal_acc_std_m_s2",
    "tilt_from_upright_rad",
    "dir_minus_upright_x",
    "dir_minus_upright_y",
    "dir_minus_upright_z",
    "before_tilt_from_upright_rad",
    "after_tilt_from_upright_rad",
];
pub const N_FEATURES: usize = FEATURE_NAMES.len();

/// HAPT's labels: 1 walking, 2 upstairs, 3 downstairs, 4 sitting, 5 standing, 6 lying,
/// 7 stand→sit, 8 sit→stand, 9 sit→lie, 10 lie→sit, 11 stand→lie, 12 lie→stand.
pub const ACTIVITY_NAMES: [&str; 12] = [
    "walking",
    "walking_upstairs",
    "walking_downstairs",
    "sitting",
    "standing",
    "lying",
    "stand_to_sit",
    "sit_to_stand",
    "sit_to_lie",
    "lie_to_sit",
    "stand_to_lie",
    "lie_to_stand",
];

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Windows whose |a| std lies in this band (walking-like) define the recording's upright
    /// sensor direction; posture is then also judged relative to it, which removes how each
    /// person happens to wear the sensor.
    pub walking_std_min_m_s2: f64,
    pub walking_std_max_m_s2: f64,
    pub window_s: f64,
    pub step_s: f64,
    /// Length of the before/after posture context.
    pub context_s: f64,
    /// Length of the long intensity window centred on the window.
    pub long_window_s: f64,
    /// Window probabilities are averaged over this many neighbours on each side.
    pub smooth_windows: usize,
    pub max_dt_s: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            walking_std_min_m_s2: 0.06 * crate::GRAVITY_M_S2,
            walking_std_max_m_s2: 0.6 * crate::GRAVITY_M_S2,
            window_s: 4.0,
            step_s: 0.32,
            context_s: 2.0,
            long_window_s: 6.0,
            smooth_windows: 3,
            max_dt_s: 0.1,
        }
    }
}

impl Params {
    pub fn validate(&self) -> Result<()> {
        for (n, v) in [
            ("window_s", self.window_s),
            ("step_s", self.step_s),
            ("context_s", self.context_s),
            ("long_window_s", self.long_window_s),
            ("max_dt_s", self.max_dt_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::value(format!("activity parameter {n} must be positive; got {v}")));
            }
        }
        Ok(())
    }
}

/// Window centres and their features (one row of N_FEATURES per window).
pub struct Windows {
    pub centre_s: Vec<f64>,
    pub features: Vec<[f64; N_FEATURES]>,
}

fn check_input(time_s: &[f64], acc: &[[f64; 3]], gyr: &[[f64; 3]]) -> Result<()> {
    check::same_len("time_s", time_s.len(), "acc_m_s2", acc.len())?;
    check::same_len("time_s", time_s.len(), "gyr_rad_s", gyr.len())?;
    check::increasing_time(time_s)?;
    check::finite3("acc_m_s2", acc)?;
    check::finite3("gyr_rad_s", gyr)?;
    check::gyro_units_rad_s("gyr_rad_s", gyr)?;
    // Specific force in g instead of m/s² has a norm near 1 at rest.
    let (m, _) = mean_std(time_s, |i| norm(&acc[i]), 0, acc.len(), f64::INFINITY);
    if !acc.is_empty() && m < 3.0 {
        return Err(Error::value(format!(
            "mean |acc_m_s2| is {m:.2}: that looks like g, not m/s² (multiply by 9.80665)"
        )));
    }
    Ok(())
}

pub fn windows(time_s: &[f64], acc: &[[f64; 3]], gyr: &[[f64; 3]], p: &Params) -> Result<Windows> {
    p.validate()?;
    check_input(time_s, acc, gyr)?;
    let mut out = Windows { centre_s: vec![], features: vec![] };
    if time_s.is_empty() {
        return Ok(out);
    }
    let (t0, t1) = (time_s[0], time_s[time_s.len() - 1]);
    let n = ((t1 - t0) / p.step_s).floor() as usize + 1;
    let dt = p.max_dt_s;
    let am = |i: usize| norm(&acc[i]);
    for k in 0..n {
        let c = t0 + k as f64 * p.step_s;
        let h = p.window_s / 2.0;
        let (lo, hi) = span(time_s, c - h, c + h);
        if hi <= lo {
            // A gap: no window here (each sample later takes the nearest window that exists).
            continue;
        }
        let (am_mean, as_std) = mean_std3(time_s, acc, lo, hi, dt);
        let (an_mean, an_std) = mean_std(time_s, am, lo, hi, dt);
        let (gm_mean, gs_std) = mean_std3(time_s, gyr, lo, hi, dt);
        let gn_mean = mean_std(time_s, |i| norm(&gyr[i]), lo, hi, dt).0;
        let ctx = |a: f64, b: f64| {
            let (l, h2) = span(time_s, a, b);
            if h2 > l { (l, h2) } else { (lo, hi) }
        };
        let before = ctx(c - h - p.context_s, c - h);
        let after = ctx(c + h, c + h + p.context_s);
        let bm = mean3(time_s, acc, before.0, before.1, dt);
        let afm = mean3(time_s, acc, after.0, after.1, dt);
        let b_std = mean_std(time_s, am, before.0, before.1, dt).1;
        let a_std = mean_std(time_s, am, after.0, after.1, dt).1;
        let long = ctx(c - p.long_window_s / 2.0, c + p.long_window_s / 2.0);
        let l_std = mean_std(time_s, am, long.0, long.1, dt).1;
        // Split the motion along and across the window's gravity direction (stairs vs level).
        let gn = norm(&am_mean).max(1e-9);
        let up = am_mean.map(|v| v / gn);
        let vert = |i: usize| acc[i][0] * up[0] + acc[i][1] * up[1] + acc[i][2] * up[2];
        let v_std = mean_std(time_s, vert, lo, hi, dt).1;
        let horiz = |i: usize| {
            let v = vert(i);
            norm(&[acc[i][0] - v * up[0], acc[i][1] - v * up[1], acc[i][2] - v * up[2]])
        };
        let h_std = mean_std(time_s, horiz, lo, hi, dt).1;
        let (v_mean, _) = mean_std(time_s, vert, lo, hi, dt);
        let skew = if v_std > 1e-9 {
            mean_std(time_s, |i| ((vert(i) - v_mean) / v_std).powi(3), lo, hi, dt).0
        } else {
            0.0
        };
        let mut vs: Vec<f64> = (lo..hi).map(vert).collect();
        vs.sort_by(f64::total_cmp);
        let q = |f: f64| vs[((vs.len() - 1) as f64 * f).round() as usize];
        // Crossings of the window mean per second: the step rate, independent of sampling.
        let mut crossings = 0.0;
        for i in lo + 1..hi {
            if (vert(i) - v_mean) * (vert(i - 1) - v_mean) < 0.0 {
                crossings += 1.0;
            }
        }
        let dur = (time_s[hi - 1] - time_s[lo]).max(dt);
        let (a_max, a_min) = max_min(am, lo, hi);
        let g_std = mean_std(time_s, |i| norm(&gyr[i]), lo, hi, dt).1;
        let lv_std = mean_std(time_s, vert, long.0, long.1, dt).1;
        let lh_std = mean_std(time_s, horiz, long.0, long.1, dt).1;
        out.centre_s.push(c);
        out.features.push([
            am_mean[0], am_mean[1], am_mean[2], as_std[0], as_std[1], as_std[2], an_mean, an_std, gm_mean[0],
            gm_mean[1], gm_mean[2], gs_std[0], gs_std[1], gs_std[2], gn_mean, bm[0], bm[1], bm[2], afm[0], afm[1],
            afm[2], b_std, a_std, l_std, v_std, h_std, skew, q(0.1), q(0.9), crossings / dur, a_max, a_min, g_std,
            lv_std, lh_std, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        ]);
    }
    add_upright_features(&mut out, p);
    Ok(out)
}

/// Second pass: the upright direction is the mean gravity direction of the walking-like windows
/// (sustained walking: the window and the 6 s around it); without any, each window counts as
/// upright (tilt 0), which keeps the features defined.
fn add_upright_features(w: &mut Windows, p: &Params) {
    let unit = |v: [f64; 3]| {
        let n = norm(&v).max(1e-9);
        v.map(|x| x / n)
    };
    let mut sum = [0.0; 3];
    let mut n = 0usize;
    for f in &w.features {
        let walking = |s: f64| s >= p.walking_std_min_m_s2 && s <= p.walking_std_max_m_s2;
        if walking(f[7]) && walking(f[23]) && f[29] > 0.5 {
            let d = unit([f[0], f[1], f[2]]);
            for k in 0..3 {
                sum[k] += d[k];
            }
            n += 1;
        }
    }
    let upright = if n > 0 { Some(unit(sum)) } else { None };
    for f in w.features.iter_mut() {
        let d = unit([f[0], f[1], f[2]]);
        let u = upright.unwrap_or(d);
        let (b, a) = (unit([f[15], f[16], f[17]]), unit([f[18], f[19], f[20]]));
        f[35] = super::features::angle(&d, &u);
        f[36] = d[0] - u[0];
        f[37] = d[1] - u[1];
        f[38] = d[2] - u[2];
        f[39] = super::features::angle(&b, &u);
        f[40] = super::features::angle(&a, &u);
    }
}

pub struct Classified {
    /// HAPT label per sample (1..12).
    pub label: Vec<i64>,
    pub centre_s: Vec<f64>,
    /// Smoothed class probabilities per window, columns in `classes` order.
    pub probability: Vec<Vec<f64>>,
    pub classes: Vec<i64>,
}

pub fn check_model(model: &TreeEnsemble) -> Result<()> {
    if model.n_features() != N_FEATURES || model.feature_names.iter().zip(FEATURE_NAMES).any(|(a, b)| a != b) {
        return Err(Error::format(format!(
            "model features {:?} are not the activity recogniser's {:?}",
            model.feature_names, FEATURE_NAMES
        )));
    }
    Ok(())
}

pub fn classify(
    time_s: &[f64],
    acc: &[[f64; 3]],
    gyr: &[[f64; 3]],
    model: &TreeEnsemble,
    p: &Params,
) -> Result<Classified> {
    check_model(model)?;
    let w = windows(time_s, acc, gyr, p)?;
    let raw: Vec<Vec<f64>> = w.features.iter().map(|f| model.predict_proba(f)).collect::<Result<_>>()?;
    let nc = model.classes.len();
    let mut prob = vec![vec![0.0; nc]; raw.len()];
    for i in 0..raw.len() {
        let lo = i.saturating_sub(p.smooth_windows);
        let hi = (i + p.smooth_windows + 1).min(raw.len());
        for j in lo..hi {
            for c in 0..nc {
                prob[i][c] += raw[j][c] / (hi - lo) as f64;
            }
        }
    }
    let win_label: Vec<i64> = prob.iter().map(|q| model.classes[TreeEnsemble::argmax(q)]).collect();
    let mut label = Vec::with_capacity(time_s.len());
    let mut k = 0usize;
    for &t in time_s {
        if win_label.is_empty() {
            break;
        }
        while k + 1 < w.centre_s.len() && (w.centre_s[k + 1] - t).abs() <= (w.centre_s[k] - t).abs() {
            k += 1;
        }
        label.push(win_label[k]);
    }
    Ok(Classified { label, centre_s: w.centre_s, probability: prob, classes: model.classes.clone() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::GRAVITY_M_S2;

    #[test]
    fn posture_context_sees_the_transition() {
        // Upright (x up) for 10 s, then lying (z up): a window just before the change has the
        // upright posture before it and the lying one after it.
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.02).collect();
        let acc: Vec<[f64; 3]> =
            t.iter().map(|&ti| if ti < 10.0 { [GRAVITY_M_S2, 0.0, 0.0] } else { [0.0, 0.0, GRAVITY_M_S2] }).collect();
        let gyr = vec![[0.0; 3]; t.len()];
        let w = windows(&t, &acc, &gyr, &Params::default()).unwrap();
        let k = w.centre_s.iter().position(|&c| (c - 8.0).abs() < 1e-9).unwrap();
        let f = w.features[k];
        assert!((f[15] - GRAVITY_M_S2).abs() < 1e-9 && f[20] > 0.9 * GRAVITY_M_S2, "{f:?}");
        assert!(f[3] < 1e-5 && f[7] < 1e-5);
    }

    #[test]
    fn g_units_are_rejected() {
        let t = [0.0, 0.02, 0.04];
        let acc = [[1.0, 0.0, 0.0]; 3];
        let e = windows(&t, &acc, &[[0.0; 3]; 3], &Params::default()).err().unwrap();
        assert!(e.message.contains("looks like g"), "{e}");
    }
}
