//! Heading drift without a magnetometer: principled constraints applied to a finished track.
//!
//! Both model the residual gyro drift about the vertical as a constant rate `ω_d` from `t0`
//! (a bias left after ZARU and the level updates); correcting a track rotates every horizontal
//! increment `p_k − p_{k−1}` by `−ω_d (t_k − t0)` about z.
//! - Dominant directions (Borenstein's heuristic drift elimination, 2009, as a batch fit): indoor
//!   walks follow corridors at multiples of 90°. Strides whose heading lies within
//!   `max_deviation_rad` of the nearest dominant direction vote, by least squares, for the drift
//!   rate that brings them onto it; turns and diagonal walking do not vote.
//! - Loop closure: when the walk is known to end where it started, the rate is the one that
//!   brings the end back to the start (grid search, then golden section), and what is left is
//!   spread over the path by distance walked. The loop closure of a track corrected this way is
//!   zero by construction, so it must not be quoted as a loop-closure *error*.

use crate::error::{check, Error, Result};
use crate::quat::Vec3;

fn wrap(a: f64, period: f64) -> f64 {
    let h = 0.5 * period;
    (a + h).rem_euclid(period) - h
}

/// The track with every horizontal increment rotated by `−rate (t − t0)`.
pub fn rotate_track(time_s: &[f64], pos_m: &[Vec3], t0_s: f64, rate_rad_s: f64) -> Vec<Vec3> {
    let mut out = Vec::with_capacity(pos_m.len());
    if pos_m.is_empty() {
        return out;
    }
    out.push(pos_m[0]);
    for k in 1..pos_m.len() {
        let a = -rate_rad_s * (0.5 * (time_s[k] + time_s[k - 1]) - t0_s);
        let (s, c) = a.sin_cos();
        let dx = pos_m[k][0] - pos_m[k - 1][0];
        let dy = pos_m[k][1] - pos_m[k - 1][1];
        let prev = out[k - 1];
        out.push([
            prev[0] + c * dx - s * dy,
            prev[1] + s * dx + c * dy,
            pos_m[k][2],
        ]);
    }
    out
}

fn interp(time_s: &[f64], pos_m: &[Vec3], t: f64) -> Vec3 {
    let i = time_s
        .partition_point(|x| *x < t)
        .clamp(1, time_s.len() - 1);
    let f = ((t - time_s[i - 1]) / (time_s[i] - time_s[i - 1])).clamp(0.0, 1.0);
    let mut p = [0.0; 3];
    for j in 0..3 {
        p[j] = pos_m[i - 1][j] + f * (pos_m[i][j] - pos_m[i - 1][j]);
    }
    p
}

fn inputs(time_s: &[f64], pos_m: &[Vec3]) -> Result<()> {
    check::same_len("time_s", time_s.len(), "pos_m", pos_m.len())?;
    if time_s.len() < 2 {
        return Err(Error::shape("a track needs at least 2 samples"));
    }
    check::increasing_time(time_s)?;
    check::finite3("pos_m", pos_m)
}

/// Drift rate from the strides between consecutive `anchor_s` times (e.g. mid-stance instants).
/// Returns `None` when fewer than `min_votes` strides lie near a dominant direction.
pub fn dominant_direction_rate(
    time_s: &[f64],
    pos_m: &[Vec3],
    anchor_s: &[f64],
    max_deviation_rad: f64,
    min_stride_m: f64,
    min_votes: usize,
) -> Result<Option<f64>> {
    inputs(time_s, pos_m)?;
    let quarter = std::f64::consts::FRAC_PI_2;
    let strides: Vec<(f64, f64, f64)> = anchor_s
        .windows(2)
        .filter_map(|w| {
            let (a, b) = (interp(time_s, pos_m, w[0]), interp(time_s, pos_m, w[1]));
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = dx.hypot(dy);
            (len >= min_stride_m).then(|| (0.5 * (w[0] + w[1]), dy.atan2(dx), len))
        })
        .collect();
    if strides.is_empty() {
        return Ok(None);
    }
    let t0 = time_s[0];
    // The reference direction: the first stride (the walk's start defines the grid).
    let psi0 = strides[0].1;
    let mut rate = 0.0;
    for _ in 0..3 {
        let (mut sxx, mut sxy, mut n) = (0.0, 0.0, 0usize);
        for &(t, psi, _) in &strides {
            let r = wrap(psi - psi0 - rate * (t - t0), quarter);
            if r.abs() <= max_deviation_rad {
                let x = t - t0;
                // Heading left after the correction so far: r ≈ δrate · x.
                sxx += x * x;
                sxy += r * x;
                n += 1;
            }
        }
        if n < min_votes || sxx <= 0.0 {
            return Ok(None);
        }
        rate += sxy / sxx;
    }
    Ok(Some(rate))
}

/// Drift rate that closes the loop, and the corrected track (remaining gap spread by distance).
pub fn close_loop(time_s: &[f64], pos_m: &[Vec3], max_rate_rad_s: f64) -> Result<(f64, Vec<Vec3>)> {
    inputs(time_s, pos_m)?;
    let t0 = time_s[0];
    let gap = |r: f64| {
        let p = rotate_track(time_s, pos_m, t0, r);
        let (a, b) = (p[0], p[p.len() - 1]);
        (b[0] - a[0]).hypot(b[1] - a[1])
    };
    let n = 400;
    let mut best = (0.0, gap(0.0));
    for i in 0..=n {
        let r = -max_rate_rad_s + 2.0 * max_rate_rad_s * i as f64 / n as f64;
        let g = gap(r);
        if g < best.1 {
            best = (r, g);
        }
    }
    let h = 2.0 * max_rate_rad_s / n as f64;
    let (mut lo, mut hi) = (best.0 - h, best.0 + h);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..60 {
        let (a, b) = (hi - phi * (hi - lo), lo + phi * (hi - lo));
        if gap(a) < gap(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    let rate = 0.5 * (lo + hi);
    let mut p = rotate_track(time_s, pos_m, t0, rate);
    let mut dist = vec![0.0; p.len()];
    for k in 1..p.len() {
        dist[k] = dist[k - 1] + (p[k][0] - p[k - 1][0]).hypot(p[k][1] - p[k - 1][1]);
    }
    let total = dist[p.len() - 1];
    let (ex, ey) = (p[p.len() - 1][0] - p[0][0], p[p.len() - 1][1] - p[0][1]);
    if total > 0.0 {
        for k in 0..p.len() {
            p[k][0] -= ex * dist[k] / total;
            p[k][1] -= ey * dist[k] / total;
        }
    }
    Ok((rate, p))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rectangle walked at 1 m/s with a heading drift of `rate`.
    fn drifting_square(rate: f64) -> (Vec<f64>, Vec<Vec3>, Vec<f64>) {
        let mut t = vec![0.0];
        let mut p = vec![[0.0; 3]];
        let dt = 0.01;
        let legs = [10.0, 5.0, 10.0, 5.0];
        let mut psi = 0.0f64;
        for leg in legs {
            let steps = (leg / dt) as usize;
            for _ in 0..steps {
                let tk = t[t.len() - 1] + dt;
                let h = psi + rate * tk;
                let last = p[p.len() - 1];
                p.push([last[0] + dt * h.cos(), last[1] + dt * h.sin(), 0.0]);
                t.push(tk);
            }
            psi += std::f64::consts::FRAC_PI_2;
        }
        let anchors: Vec<f64> = (0..30).map(|i| i as f64).collect();
        (t, p, anchors)
    }

    #[test]
    fn dominant_directions_recover_the_drift_rate() {
        let rate = 0.004;
        let (t, p, a) = drifting_square(rate);
        let est = dominant_direction_rate(&t, &p, &a, 0.25, 0.3, 5)
            .unwrap()
            .unwrap();
        assert!((est - rate).abs() < 2e-4, "{est}");
    }

    #[test]
    fn loop_closure_recovers_the_drift_rate_and_closes() {
        let rate = -0.006;
        let (t, p, _) = drifting_square(rate);
        let (est, q) = close_loop(&t, &p, 0.05).unwrap();
        assert!((est - rate).abs() < 3e-4, "{est}");
        let (a, b) = (q[0], q[q.len() - 1]);
        assert!((b[0] - a[0]).hypot(b[1] - a[1]) < 1e-9);
    }
}
