//! The activity recogniser's window features (first pass over the recording): 4 s windows
//! every 0.32 s described by posture (mean specific force), motion intensity and rotation, plus
//! the posture just before and just after each window — a transition is defined by the
//! postures it joins. The second pass (`har_upright.rs`) turns the sensor-frame directions
//! into angles against the recording's own upright direction; the model sees `FEATURE_NAMES`.

use super::features::{max_min, mean3, mean_std, mean_std3, norm, span};
use super::har::Params;
use crate::error::{check, Error, Result};

const MODEL: bool = true;
const FRAME: bool = false;
/// Everything computed per window, in column order, each name with whether the model sees it:
/// `MODEL` columns are the model's features (`FEATURE_NAMES`, in this order); `FRAME` columns
/// are sensor-frame directions that only serve to derive the frame-free features.
const RAW_COLUMNS: [(&str, bool); 61] = [
    ("acc_mean_x_m_s2", FRAME),
    ("acc_mean_y_m_s2", FRAME),
    ("acc_mean_z_m_s2", FRAME),
    ("acc_std_x_m_s2", MODEL),
    ("acc_std_y_m_s2", MODEL),
    ("acc_std_z_m_s2", MODEL),
    ("acc_norm_mean_m_s2", MODEL),
    ("acc_norm_std_m_s2", MODEL),
    ("gyr_mean_x_rad_s", FRAME),
    ("gyr_mean_y_rad_s", FRAME),
    ("gyr_mean_z_rad_s", FRAME),
    ("gyr_std_x_rad_s", MODEL),
    ("gyr_std_y_rad_s", MODEL),
    ("gyr_std_z_rad_s", MODEL),
    ("gyr_norm_mean_rad_s", MODEL),
    ("before_acc_mean_x_m_s2", FRAME),
    ("before_acc_mean_y_m_s2", FRAME),
    ("before_acc_mean_z_m_s2", FRAME),
    ("after_acc_mean_x_m_s2", FRAME),
    ("after_acc_mean_y_m_s2", FRAME),
    ("after_acc_mean_z_m_s2", FRAME),
    ("before_acc_norm_std_m_s2", MODEL),
    ("after_acc_norm_std_m_s2", MODEL),
    ("long_acc_norm_std_m_s2", MODEL),
    ("vertical_acc_std_m_s2", MODEL),
    ("horizontal_acc_std_m_s2", MODEL),
    ("vertical_acc_skew", MODEL),
    ("vertical_acc_p10_m_s2", MODEL),
    ("vertical_acc_p90_m_s2", MODEL),
    ("vertical_crossing_rate_hz", MODEL),
    ("acc_norm_max_m_s2", MODEL),
    ("acc_norm_min_m_s2", MODEL),
    ("gyr_norm_std_rad_s", MODEL),
    ("long_vertical_acc_std_m_s2", MODEL),
    ("long_horizontal_acc_std_m_s2", MODEL),
    ("tilt_from_upright_rad", MODEL),
    ("dir_minus_upright_x", MODEL),
    ("dir_minus_upright_y", MODEL),
    ("dir_minus_upright_z", MODEL),
    ("before_tilt_from_upright_rad", MODEL),
    ("after_tilt_from_upright_rad", MODEL),
    ("gyr_vertical_std_rad_s", MODEL),
    ("gyr_horizontal_std_rad_s", MODEL),
    ("vertical_acc_half_diff_m_s2", MODEL),
    ("after_minus_before_dir_x", MODEL),
    ("after_minus_before_dir_y", MODEL),
    ("after_minus_before_dir_z", MODEL),
    ("long_tilt_from_upright_rad", MODEL),
    ("long_dir_minus_upright_x", FRAME),
    ("long_dir_minus_upright_y", FRAME),
    ("long_dir_minus_upright_z", FRAME),
    ("still_run_tilt_from_upright_rad", MODEL),
    ("still_run_dir_minus_upright_x", FRAME),
    ("still_run_dir_minus_upright_y", FRAME),
    ("still_run_dir_minus_upright_z", FRAME),
    ("vertical_acc_std_rel_walking", MODEL),
    ("horizontal_acc_std_rel_walking", MODEL),
    ("crossing_rate_rel_walking", MODEL),
    ("gyr_norm_mean_rel_walking", MODEL),
    ("tilt_minus_previous_still_run_rad", MODEL),
    ("tilt_minus_next_still_run_rad", MODEL),
];
pub(super) const N_RAW: usize = RAW_COLUMNS.len();
#[cfg(test)]
const RAW_NAMES: [&str; N_RAW] = names_of::<N_RAW>(&RAW_COLUMNS, false);

/// The model's features: gravity enters as angles to the recording's own upright direction,
/// motion as magnitudes and per-axis spreads, so turning the sensor over (any axis flipped:
/// worn facing in or out, upside down) changes no feature but the signs of the after−before
/// and the lean (direction − upright) components. Those signed components tell leaning forward
/// (upstairs) from leaning back (downstairs, sitting) and, like the per-axis spreads, depend
/// on a general rotation of the sensor about the body.
pub const FEATURE_NAMES: [&str; N_FEATURES] = names_of::<N_FEATURES>(&RAW_COLUMNS, true);
pub const N_FEATURES: usize = count_model(&RAW_COLUMNS);
/// Where each model feature sits among the raw columns, derived at compile time.
const FEATURE_COLUMNS: [usize; N_FEATURES] = model_columns::<N_FEATURES>(&RAW_COLUMNS);

const fn count_model<const R: usize>(raw: &[(&str, bool); R]) -> usize {
    let (mut n, mut j) = (0, 0);
    while j < R {
        if raw[j].1 {
            n += 1;
        }
        j += 1;
    }
    n
}

/// Indices of the model columns (`MODEL`), in column order.
const fn model_columns<const K: usize>(raw: &[(&str, bool)]) -> [usize; K] {
    let mut out = [0usize; K];
    let (mut i, mut j) = (0, 0);
    while j < raw.len() {
        if raw[j].1 {
            out[i] = j;
            i += 1;
        }
        j += 1;
    }
    assert!(i == K, "K is not the number of model columns");
    out
}

/// The names of the model columns (`only_model`) or of all columns.
const fn names_of<const K: usize>(
    raw: &[(&'static str, bool)],
    only_model: bool,
) -> [&'static str; K] {
    let mut out = [""; K];
    let (mut i, mut j) = (0, 0);
    while j < raw.len() {
        if raw[j].1 || !only_model {
            out[i] = raw[j].0;
            i += 1;
        }
        j += 1;
    }
    assert!(i == K, "K is not the number of names");
    out
}

/// Window centres and their features (one row of N_FEATURES per window, FEATURE_NAMES order).
pub struct Windows {
    pub centre_s: Vec<f64>,
    pub features: Vec<[f64; N_FEATURES]>,
}

pub(super) struct RawWindows {
    pub(super) centre_s: Vec<f64>,
    pub(super) features: Vec<[f64; N_RAW]>,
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
    let mut out = RawWindows {
        centre_s: vec![],
        features: vec![],
    };
    if time_s.is_empty() {
        return Ok(Windows {
            centre_s: vec![],
            features: vec![],
        });
    }
    let (t0, t1) = (time_s[0], time_s[time_s.len() - 1]);
    let n = ((t1 - t0) / p.step_s).floor() as usize + 1;
    let dt = p.max_dt_s;
    let am = |i: usize| norm(&acc[i]);
    // Long posture means over many windows: time-weighted prefix sums keep this O(N).
    let mut cum_w = vec![0.0; time_s.len() + 1];
    let mut cum_a = vec![[0.0; 3]; time_s.len() + 1];
    for i in 0..time_s.len() {
        let w = super::features::weight(time_s, i, dt);
        cum_w[i + 1] = cum_w[i] + w;
        for j in 0..3 {
            cum_a[i + 1][j] = cum_a[i][j] + w * acc[i][j];
        }
    }
    let mut long_mean = Vec::with_capacity(n);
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
            if h2 > l {
                (l, h2)
            } else {
                (lo, hi)
            }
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
            norm(&[
                acc[i][0] - v * up[0],
                acc[i][1] - v * up[1],
                acc[i][2] - v * up[2],
            ])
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
        let gyr_up = |i: usize| gyr[i][0] * up[0] + gyr[i][1] * up[1] + gyr[i][2] * up[2];
        let gv_std = mean_std(time_s, gyr_up, lo, hi, dt).1;
        let gh = |i: usize| {
            let v = gyr_up(i);
            norm(&[
                gyr[i][0] - v * up[0],
                gyr[i][1] - v * up[1],
                gyr[i][2] - v * up[2],
            ])
        };
        let gh_std = mean_std(time_s, gh, lo, hi, dt).1;
        let (h1, h2) = (ctx(c - p.half_s, c), ctx(c, c + p.half_s));
        let half_diff =
            mean_std(time_s, vert, h1.0, h1.1, dt).0 - mean_std(time_s, vert, h2.0, h2.1, dt).0;
        let (l0, l1) = span(
            time_s,
            c - p.long_context_s / 2.0,
            c + p.long_context_s / 2.0,
        );
        let wsum = cum_w[l1] - cum_w[l0];
        long_mean.push(if wsum > 0.0 {
            [0, 1, 2].map(|j| (cum_a[l1][j] - cum_a[l0][j]) / wsum)
        } else {
            am_mean
        });
        out.centre_s.push(c);
        out.features.push([
            am_mean[0],
            am_mean[1],
            am_mean[2],
            as_std[0],
            as_std[1],
            as_std[2],
            an_mean,
            an_std,
            gm_mean[0],
            gm_mean[1],
            gm_mean[2],
            gs_std[0],
            gs_std[1],
            gs_std[2],
            gn_mean,
            bm[0],
            bm[1],
            bm[2],
            afm[0],
            afm[1],
            afm[2],
            b_std,
            a_std,
            l_std,
            v_std,
            h_std,
            skew,
            q(0.1),
            q(0.9),
            crossings / dur,
            a_max,
            a_min,
            g_std,
            lv_std,
            lh_std,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            gv_std,
            gh_std,
            half_diff,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ]);
    }
    super::har_upright::add_upright_features(&mut out, &long_mean, p);
    let features = out
        .features
        .iter()
        .map(|r| FEATURE_COLUMNS.map(|c| r[c]))
        .collect();
    Ok(Windows {
        centre_s: out.centre_s,
        features,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::GRAVITY_M_S2;

    #[test]
    fn feature_columns_name_the_model_features() {
        // The columns the shipped model was trained on (before they were derived by name).
        let trained = [
            3, 4, 5, 6, 7, 11, 12, 13, 14, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34,
            35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 51, 55, 56, 57, 58, 59, 60,
        ];
        assert_eq!(FEATURE_COLUMNS, trained);
        let mut seen = std::collections::HashSet::new();
        assert!(
            RAW_NAMES.iter().all(|n| seen.insert(*n)),
            "RAW_NAMES has a duplicate"
        );
    }

    #[test]
    fn posture_context_sees_the_transition() {
        // Upright (x up) for 10 s, then lying (z up): a window just before the change has the
        // upright posture before it and the lying one after it.
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.02).collect();
        let acc: Vec<[f64; 3]> = t
            .iter()
            .map(|&ti| {
                if ti < 10.0 {
                    [GRAVITY_M_S2, 0.0, 0.0]
                } else {
                    [0.0, 0.0, GRAVITY_M_S2]
                }
            })
            .collect();
        let gyr = vec![[0.0; 3]; t.len()];
        let w = windows(&t, &acc, &gyr, &Params::default()).unwrap();
        let k = w
            .centre_s
            .iter()
            .position(|&c| (c - 8.0).abs() < 1e-9)
            .unwrap();
        let f = |name: &str| w.features[k][FEATURE_NAMES.iter().position(|n| *n == name).unwrap()];
        // No walking: the window's own direction stands in for upright.
        assert!(f("before_tilt_from_upright_rad").abs() < 1e-6);
        assert!(
            (f("after_tilt_from_upright_rad") - std::f64::consts::FRAC_PI_2).abs() < 0.05,
            "{}",
            f("after_tilt_from_upright_rad")
        );
        assert!(f("acc_std_x_m_s2") < 1e-5 && f("acc_norm_std_m_s2") < 1e-5);
        assert!(f("after_minus_before_dir_z") > 0.9);
    }

    #[test]
    fn features_do_not_depend_on_the_sensor_being_turned_over() {
        // The same walking-then-sitting signal with the sensor turned 180° about its x axis.
        let t: Vec<f64> = (0..2000).map(|i| i as f64 * 0.02).collect();
        let acc: Vec<[f64; 3]> = t
            .iter()
            .map(|&ti| {
                if ti < 20.0 {
                    let b = 0.25 * (2.0 * std::f64::consts::PI * 1.8 * ti).sin();
                    [GRAVITY_M_S2 * (1.0 + b), 0.3 * b, 0.1 * b]
                } else {
                    [GRAVITY_M_S2 * 0.94, GRAVITY_M_S2 * 0.34, 0.0]
                }
            })
            .collect();
        let gyr: Vec<[f64; 3]> = t
            .iter()
            .map(|&ti| [0.1 * (3.0 * ti).sin(), 0.2 * (2.0 * ti).cos(), 0.05])
            .collect();
        let turn = |v: &[f64; 3]| [v[0], -v[1], -v[2]];
        let acc2: Vec<[f64; 3]> = acc.iter().map(turn).collect();
        let gyr2: Vec<[f64; 3]> = gyr.iter().map(turn).collect();
        let (w1, w2) = (
            windows(&t, &acc, &gyr, &Params::default()).unwrap(),
            windows(&t, &acc2, &gyr2, &Params::default()).unwrap(),
        );
        let signed = [
            "after_minus_before_dir_x",
            "after_minus_before_dir_y",
            "after_minus_before_dir_z",
            "dir_minus_upright_x",
            "dir_minus_upright_y",
            "dir_minus_upright_z",
        ];
        for (a, b) in w1.features.iter().zip(&w2.features) {
            for (j, name) in FEATURE_NAMES.iter().enumerate() {
                if signed.contains(name) {
                    assert!((a[j].abs() - b[j].abs()).abs() < 1e-9, "{name}");
                } else {
                    assert!(
                        (a[j] - b[j]).abs() < 1e-9 * (1.0 + a[j].abs()),
                        "{name}: {} vs {}",
                        a[j],
                        b[j]
                    );
                }
            }
        }
    }

    #[test]
    fn g_units_are_rejected() {
        let t = [0.0, 0.02, 0.04];
        let acc = [[1.0, 0.0, 0.0]; 3];
        let e = windows(&t, &acc, &[[0.0; 3]; 3], &Params::default())
            .err()
            .unwrap();
        assert!(e.message.contains("looks like g"), "{e}");
    }
}
