//! Window statistics shared by the fall detector and the activity recogniser. Every statistic
//! weights samples by their time step, so irregular sampling (the thesis device's ≈30 Hz with
//! ±30 % jitter) gives the same answer as a regular stream of the same signal.

/// Median of the values (sorted in place, NaN last by `total_cmp`); NaN when empty. The one
/// median of the analysis code (baseline, posture levels).
pub fn median(v: &mut [f64]) -> f64 {
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Euclidean norm of a 3-vector.
pub fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Angle between two vectors, rad (0 when either is zero).
pub fn angle(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let (na, nb) = (norm(a), norm(b));
    if na == 0.0 || nb == 0.0 {
        return 0.0;
    }
    let c = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (na * nb);
    c.clamp(-1.0, 1.0).acos()
}

/// Index range `[lo, hi)` of the samples with `t0 <= t < t1` in increasing `time_s`.
pub fn span(time_s: &[f64], t0: f64, t1: f64) -> (usize, usize) {
    let lo = time_s.partition_point(|&t| t < t0);
    let hi = time_s.partition_point(|&t| t < t1);
    (lo, hi.max(lo))
}

/// Time step of sample `i` for weighting: the gap to the previous sample, capped so that a
/// gap in the data does not give one sample a huge weight.
pub fn weight(time_s: &[f64], i: usize, max_dt_s: f64) -> f64 {
    let dt = if i > 0 {
        time_s[i] - time_s[i - 1]
    } else if time_s.len() > 1 {
        time_s[1] - time_s[0]
    } else {
        max_dt_s
    };
    dt.clamp(0.0, max_dt_s)
}

/// Time-weighted mean and standard deviation of a scalar series over `[lo, hi)`.
pub fn mean_std(
    time_s: &[f64],
    x: impl Fn(usize) -> f64,
    lo: usize,
    hi: usize,
    max_dt_s: f64,
) -> (f64, f64) {
    let (mut sw, mut s1, mut s2) = (0.0, 0.0, 0.0);
    for i in lo..hi {
        let w = weight(time_s, i, max_dt_s);
        let v = x(i);
        sw += w;
        s1 += w * v;
        s2 += w * v * v;
    }
    if sw <= 0.0 {
        return if hi > lo { (x(lo), 0.0) } else { (0.0, 0.0) };
    }
    let m = s1 / sw;
    (m, (s2 / sw - m * m).max(0.0).sqrt())
}

/// Time-weighted mean vector over `[lo, hi)`.
pub fn mean3(time_s: &[f64], rows: &[[f64; 3]], lo: usize, hi: usize, max_dt_s: f64) -> [f64; 3] {
    let mut out = [0.0; 3];
    for k in 0..3 {
        out[k] = mean_std(time_s, |i| rows[i][k], lo, hi, max_dt_s).0;
    }
    out
}

/// Time-weighted mean and standard deviation per axis over `[lo, hi)`.
pub fn mean_std3(
    time_s: &[f64],
    rows: &[[f64; 3]],
    lo: usize,
    hi: usize,
    max_dt_s: f64,
) -> ([f64; 3], [f64; 3]) {
    let (mut m, mut s) = ([0.0; 3], [0.0; 3]);
    for k in 0..3 {
        let (a, b) = mean_std(time_s, |i| rows[i][k], lo, hi, max_dt_s);
        m[k] = a;
        s[k] = b;
    }
    (m, s)
}

/// Maximum and minimum of a scalar series over `[lo, hi)` (both NaN-free; 0 if empty).
pub fn max_min(x: impl Fn(usize) -> f64, lo: usize, hi: usize) -> (f64, f64) {
    if hi <= lo {
        return (0.0, 0.0);
    }
    let (mut mx, mut mn) = (f64::NEG_INFINITY, f64::INFINITY);
    for i in lo..hi {
        let v = x(i);
        mx = mx.max(v);
        mn = mn.min(v);
    }
    (mx, mn)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weighted_stats_ignore_sampling_pattern() {
        // A constant-then-step signal sampled regularly and irregularly gives the same mean.
        let t1: Vec<f64> = (0..100).map(|i| i as f64 * 0.01).collect();
        let mut t2 = vec![0.0];
        while *t2.last().unwrap() < 0.99 {
            let k = t2.len();
            t2.push(t2[k - 1] + if k % 2 == 0 { 0.005 } else { 0.015 });
        }
        let f = |t: f64| if t < 0.5 { 1.0 } else { 3.0 };
        let (m1, _) = mean_std(&t1, |i| f(t1[i]), 0, t1.len(), 0.1);
        let (m2, _) = mean_std(&t2, |i| f(t2[i]), 0, t2.len(), 0.1);
        assert!(
            (m1 - 2.0).abs() < 0.03 && (m2 - 2.0).abs() < 0.03,
            "{m1} {m2}"
        );
    }

    #[test]
    fn angle_and_span() {
        assert!(
            (angle(&[1.0, 0.0, 0.0], &[0.0, 2.0, 0.0]) - std::f64::consts::FRAC_PI_2).abs() < 1e-12
        );
        assert_eq!(span(&[0.0, 1.0, 2.0, 3.0], 0.5, 2.5), (1, 3));
        assert_eq!(span(&[0.0, 1.0], 5.0, 2.0), (2, 2));
    }

    #[test]
    fn median_of_odd_even_and_empty() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&mut [-1.0]), -1.0);
        assert!(median(&mut []).is_nan());
    }
}
