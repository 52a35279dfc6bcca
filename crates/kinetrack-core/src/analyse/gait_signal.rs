//! Signal helpers of the gait analyses: a uniform grid for irregularly timed samples (the thesis
//! device runs at an irregular ≈30 Hz), a zero-phase Butterworth low-pass on that grid, and peak
//! picking with height, prominence and minimum distance (scipy's `find_peaks` semantics).

/// A uniform time grid spanning `time_s` at its median sample step, and `values` linearly
/// interpolated onto it. Filtering on the grid keeps cut-offs in Hz whatever the device timing.
pub fn to_uniform_grid(time_s: &[f64], values: &[f64]) -> (f64, f64, Vec<f64>) {
    let n = time_s.len();
    let mut steps: Vec<f64> = time_s.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(|a, b| a.total_cmp(b));
    let dt = steps[steps.len() / 2];
    let t0 = time_s[0];
    let m = ((time_s[n - 1] - t0) / dt).floor() as usize + 1;
    let mut out = Vec::with_capacity(m);
    let mut j = 0;
    for k in 0..m {
        let t = t0 + k as f64 * dt;
        while j + 2 < n && time_s[j + 1] < t {
            j += 1;
        }
        let (ta, tb) = (time_s[j], time_s[(j + 1).min(n - 1)]);
        let f = if tb > ta {
            ((t - ta) / (tb - ta)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(values[j] + f * (values[(j + 1).min(n - 1)] - values[j]));
    }
    (t0, dt, out)
}

/// Second-order Butterworth low-pass (bilinear transform) run forward and backward: zero
/// phase, so a peak stays where the event is. Edges padded by odd reflection, like filtfilt.
pub fn lowpass_zero_phase(x: &[f64], cutoff_hz: f64, dt_s: f64) -> Vec<f64> {
    if x.len() < 3 {
        return x.to_vec();
    }
    let fs = 1.0 / dt_s;
    let fc = cutoff_hz.min(0.45 * fs);
    let k = (std::f64::consts::PI * fc / fs).tan();
    let norm = 1.0 / (1.0 + std::f64::consts::SQRT_2 * k + k * k);
    let b0 = k * k * norm;
    let (b1, b2) = (2.0 * b0, b0);
    let a1 = 2.0 * (k * k - 1.0) * norm;
    let a2 = (1.0 - std::f64::consts::SQRT_2 * k + k * k) * norm;
    let pad = ((3.0 * fs / fc).ceil() as usize).min(x.len() - 1);
    let n = x.len();
    let mut ext = Vec::with_capacity(n + 2 * pad);
    for i in (1..=pad).rev() {
        ext.push(2.0 * x[0] - x[i]);
    }
    ext.extend_from_slice(x);
    for i in 1..=pad {
        ext.push(2.0 * x[n - 1] - x[n - 1 - i]);
    }
    let run = |v: &mut Vec<f64>| {
        // Direct form II transposed, started in the steady state of the first value.
        let x0 = v[0];
        let (mut z1, mut z2) = ((1.0 - b0) * x0, (b2 - a2) * x0);
        for s in v.iter_mut() {
            let xi = *s;
            let y = b0 * xi + z1;
            z1 = b1 * xi - a1 * y + z2;
            z2 = b2 * xi - a2 * y;
            *s = y;
        }
    };
    run(&mut ext);
    ext.reverse();
    run(&mut ext);
    ext.reverse();
    ext[pad..pad + n].to_vec()
}

/// Local maxima at least `min_height` high, standing `min_prominence` above the higher of the
/// two lowest points between them and the next higher sample on each side (searched at most
/// `half_window` samples each way, `prominence`), and at least `min_distance` samples apart
/// (higher peaks win). Indices increasing.
pub fn find_peaks(
    x: &[f64],
    min_height: f64,
    min_prominence: f64,
    min_distance: usize,
    half_window: usize,
) -> Vec<usize> {
    let n = x.len();
    let mut cand = Vec::new();
    let mut i = 1;
    while i + 1 < n {
        if x[i] > x[i - 1] {
            // A plateau counts once, at its middle.
            let mut j = i;
            while j + 1 < n && x[j + 1] == x[i] {
                j += 1;
            }
            if j + 1 < n && x[j + 1] < x[i] && x[i] >= min_height {
                cand.push((i + j) / 2);
            }
            i = j + 1;
        } else {
            i += 1;
        }
    }
    let cand: Vec<usize> = cand
        .into_iter()
        .filter(|&p| prominence(x, p, half_window) >= min_prominence)
        .collect();
    let mut order: Vec<usize> = (0..cand.len()).collect();
    order.sort_by(|&a, &b| x[cand[b]].total_cmp(&x[cand[a]]));
    let mut keep = vec![true; cand.len()];
    for &o in &order {
        if !keep[o] {
            continue;
        }
        let p = cand[o];
        let mut k = o;
        while k > 0 && p - cand[k - 1] < min_distance {
            k -= 1;
            keep[k] = false;
        }
        let mut k = o + 1;
        while k < cand.len() && cand[k] - p < min_distance {
            keep[k] = false;
            k += 1;
        }
    }
    cand.into_iter()
        .zip(keep)
        .filter(|(_, k)| *k)
        .map(|(p, _)| p)
        .collect()
}

/// Height of peak `p` above the higher of the lowest points between it and the next higher
/// sample on each side, looking at most `half_window` samples each way (scipy's `wlen`). The
/// bound makes a peak's prominence local: unbounded, the last peak of a walk followed by a long
/// quiet stretch depended on samples arbitrarily far away, so a stream cut into chunks found
/// other contacts than one run.
pub fn prominence(x: &[f64], p: usize, half_window: usize) -> f64 {
    let h = x[p];
    let lo = p.saturating_sub(half_window);
    let hi = p.saturating_add(half_window).min(x.len() - 1);
    let mut left_min = h;
    for i in (lo..p).rev() {
        if x[i] > h {
            break;
        }
        left_min = left_min.min(x[i]);
    }
    let mut right_min = h;
    for &v in &x[p + 1..=hi] {
        if v > h {
            break;
        }
        right_min = right_min.min(v);
    }
    h - left_min.max(right_min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lowpass_passes_dc_and_kills_high_frequency() {
        let dt = 0.01;
        let x: Vec<f64> = (0..1000)
            .map(|i| 2.0 + (2.0 * std::f64::consts::PI * 20.0 * i as f64 * dt).sin())
            .collect();
        let y = lowpass_zero_phase(&x, 2.0, dt);
        for v in &y[100..900] {
            assert!((v - 2.0).abs() < 0.01, "{v}");
        }
    }

    #[test]
    fn zero_phase_keeps_a_sine_peak_in_place() {
        let dt = 0.01;
        let x: Vec<f64> = (0..1000)
            .map(|i| (2.0 * std::f64::consts::PI * 1.0 * i as f64 * dt).sin())
            .collect();
        let y = lowpass_zero_phase(&x, 3.0, dt);
        let p = find_peaks(&y, 0.5, 0.5, 25, usize::MAX);
        assert_eq!(p.len(), 10);
        for (k, &i) in p.iter().enumerate() {
            assert!((i as f64 - (25.0 + 100.0 * k as f64)).abs() <= 1.0, "{i}");
        }
    }

    #[test]
    fn peaks_obey_prominence_and_distance() {
        let x = [0.0, 1.0, 0.9, 1.05, 0.0, 3.0, 0.0, 0.2, 0.1, 0.0];
        assert_eq!(find_peaks(&x, 0.5, 0.5, 1, usize::MAX), vec![3, 5]);
        assert_eq!(find_peaks(&x, 0.5, 0.5, 3, usize::MAX), vec![5]);
        assert_eq!(find_peaks(&x, 0.0, 0.0, 1, usize::MAX), vec![1, 3, 5, 7]);
    }

    #[test]
    fn prominence_is_judged_within_the_window() {
        // A peak of 1 on a ridge at 0.5, in a valley that falls to −5 far on both sides.
        let mut x: Vec<f64> = (0..50).map(|i| -5.0 + 0.11 * i as f64).collect();
        x.extend([0.5, 0.75, 1.0, 0.75, 0.5]);
        x.extend((0..50).map(|i| 0.39 - 0.11 * i as f64));
        assert!((prominence(&x, 52, 2) - 0.5).abs() < 1e-12);
        assert!((prominence(&x, 52, usize::MAX) - (1.0 - 0.39 + 0.11 * 49.0)).abs() < 1e-9);
        assert_eq!(prominence(&x, 52, 0), 0.0);
    }

    #[test]
    fn grid_interpolates_irregular_samples() {
        let t = [0.0, 0.03, 0.07, 0.1, 0.13];
        let v: Vec<f64> = t.iter().map(|x| 2.0 * x).collect();
        let (t0, dt, g) = to_uniform_grid(&t, &v);
        assert_eq!(t0, 0.0);
        assert!((dt - 0.03).abs() < 1e-12);
        for (k, x) in g.iter().enumerate() {
            assert!((x - 2.0 * k as f64 * dt).abs() < 1e-12);
        }
    }
}
