//! The activity recogniser's second pass over the windows of a whole recording: the upright
//! direction learned from its steady walking, posture as angles against it, intensities
//! relative to its median walking window, and the still runs (a posture held) with the tilt
//! against the previous and the next one.

use super::features::norm;
use super::har::Params;
use super::har_windows::{RawWindows, N_RAW};

/// Second pass over the whole recording. The upright direction is the mean gravity direction
/// of the walking-like windows (sustained walking: the window and the 6 s around it); without
/// any, each window counts as upright (tilt 0), which keeps the features defined. Intensities
/// are also expressed relative to the recording's median walking window (stairs against this
/// person's level walking), and still windows take the posture of their whole still run.
pub(super) fn add_upright_features(w: &mut RawWindows, long_mean: &[[f64; 3]], p: &Params) {
    let unit = |v: [f64; 3]| {
        let n = norm(&v).max(1e-9);
        v.map(|x| x / n)
    };
    let walking = |f: &[f64; N_RAW]| {
        let band = |s: f64| s >= p.walking_std_min_m_s2 && s <= p.walking_std_max_m_s2;
        let steady = super::features::angle(&[f[15], f[16], f[17]], &[f[18], f[19], f[20]]);
        band(f[7]) && band(f[23]) && f[29] > 0.5 && steady < p.walking_steady_max_rad
    };
    let mut sum = [0.0; 3];
    let mut n = 0usize;
    for f in w.features.iter().filter(|f| walking(f)) {
        let d = unit([f[0], f[1], f[2]]);
        for k in 0..3 {
            sum[k] += d[k];
        }
        n += 1;
    }
    let upright = if n > 0 { Some(unit(sum)) } else { None };
    // Reference intensities: medians over the walking windows (over all windows without any).
    let reference = |col: usize| {
        let mut v: Vec<f64> = w
            .features
            .iter()
            .filter(|f| n == 0 || walking(f))
            .map(|f| f[col])
            .collect();
        v.sort_by(f64::total_cmp);
        let m = if v.is_empty() { 0.0 } else { v[v.len() / 2] };
        if m > 1e-9 {
            m
        } else {
            1.0
        }
    };
    let refs = [24, 25, 29, 14].map(|c| (c, reference(c)));
    // Still runs: consecutive windows with |a| std below the threshold share their mean direction.
    let nw = w.features.len();
    let mut run_dir: Vec<[f64; 3]> = w
        .features
        .iter()
        .map(|f| unit([f[0], f[1], f[2]]))
        .collect();
    let mut runs: Vec<(usize, usize)> = vec![];
    let mut i = 0;
    while i < nw {
        if w.features[i][7] >= p.still_std_max_m_s2 {
            i += 1;
            continue;
        }
        let mut j = i;
        let mut s = [0.0; 3];
        while j < nw && w.features[j][7] < p.still_std_max_m_s2 {
            for k in 0..3 {
                s[k] += w.features[j][k];
            }
            j += 1;
        }
        let d = unit(s);
        run_dir[i..j].iter_mut().for_each(|r| *r = d);
        if j - i >= p.still_run_min_windows.max(1) {
            runs.push((i, j));
        }
        i = j;
    }
    for (k, f) in w.features.iter_mut().enumerate() {
        let d = unit([f[0], f[1], f[2]]);
        let u = upright.unwrap_or(d);
        let (b, a) = (unit([f[15], f[16], f[17]]), unit([f[18], f[19], f[20]]));
        let (l, r) = (unit(long_mean[k]), run_dir[k]);
        let (lu, ru) = (upright.unwrap_or(l), upright.unwrap_or(r));
        f[35] = super::features::angle(&d, &u);
        f[36] = d[0] - u[0];
        f[37] = d[1] - u[1];
        f[38] = d[2] - u[2];
        f[39] = super::features::angle(&b, &u);
        f[40] = super::features::angle(&a, &u);
        for j in 0..3 {
            f[44 + j] = a[j] - b[j];
            f[48 + j] = l[j] - lu[j];
            f[52 + j] = r[j] - ru[j];
        }
        f[47] = super::features::angle(&l, &lu);
        f[51] = super::features::angle(&r, &ru);
        for (o, (c, m)) in refs.iter().enumerate() {
            f[55 + o] = f[*c] / m;
        }
    }
    // The window's (still-run) tilt against the previous and the next long still run; 0 when
    // there is none on that side.
    let mut r = 0usize; // first run not ending at or before k
    for k in 0..nw {
        while r < runs.len() && runs[r].1 <= k {
            r += 1;
        }
        let tilt = w.features[k][51];
        let prev = if r > 0 {
            tilt - w.features[runs[r - 1].0][51]
        } else {
            0.0
        };
        // The next run starts after k: skip the one containing k.
        let n = if r < runs.len() && runs[r].0 <= k {
            r + 1
        } else {
            r
        };
        let next = if n < runs.len() {
            tilt - w.features[runs[n].0][51]
        } else {
            0.0
        };
        w.features[k][59] = prev;
        w.features[k][60] = next;
    }
}
