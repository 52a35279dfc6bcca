//! Static segments of a continuous recording: the poses of a six-position calibration.
//!
//! A sample is static when, over a centred window, the per-axis standard deviations of both
//! the accelerometer and the gyro stay below limits; runs of static samples that last at least
//! `min_duration_s` are segments. The window makes each run stop half a window short of the
//! motion around it, so transitions do not leak into the pose means. This is a batch,
//! non-causal test over whole poses; the streaming rest detector of the filters is `crate::rest`.

use super::{max3, mean_std3};
use crate::error::Result;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentParams {
    pub window_s: f64,
    pub min_duration_s: f64,
    pub gyr_std_max_rad_s: f64,
    pub acc_std_max_m_s2: f64,
}

impl Default for SegmentParams {
    fn default() -> Self {
        SegmentParams {
            window_s: 1.0,
            min_duration_s: 2.0,
            gyr_std_max_rad_s: 0.03,
            acc_std_max_m_s2: 0.1,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// First sample and one past the last.
    pub start: usize,
    pub stop: usize,
    pub duration_s: f64,
    pub mean_acc_m_s2: [f64; 3],
    pub mean_gyr_rad_s: [f64; 3],
    pub std_acc_m_s2: [f64; 3],
}

/// Prefix sums of x and x² per axis, for the O(1) standard deviation of a sliding window.
struct Prefix {
    s: Vec<[f64; 3]>,
    s2: Vec<[f64; 3]>,
}

impl Prefix {
    fn new(rows: &[[f64; 3]]) -> Prefix {
        let mut s = vec![[0.0; 3]; rows.len() + 1];
        let mut s2 = vec![[0.0; 3]; rows.len() + 1];
        for (k, r) in rows.iter().enumerate() {
            for i in 0..3 {
                s[k + 1][i] = s[k][i] + r[i];
                s2[k + 1][i] = s2[k][i] + r[i] * r[i];
            }
        }
        Prefix { s, s2 }
    }
    fn std(&self, a: usize, b: usize) -> [f64; 3] {
        let n = (b - a) as f64;
        let mut sd = [0.0; 3];
        for i in 0..3 {
            let m = (self.s[b][i] - self.s[a][i]) / n;
            sd[i] = ((self.s2[b][i] - self.s2[a][i]) / n - m * m)
                .max(0.0)
                .sqrt();
        }
        sd
    }
}

pub fn static_segments(
    time_s: &[f64],
    gyr_rad_s: &[[f64; 3]],
    acc_m_s2: &[[f64; 3]],
    p: &SegmentParams,
) -> Result<Vec<Segment>> {
    super::check_rest_input(
        time_s,
        gyr_rad_s,
        acc_m_s2,
        &[
            ("window_s", p.window_s),
            ("min_duration_s", p.min_duration_s),
            ("gyr_std_max_rad_s", p.gyr_std_max_rad_s),
            ("acc_std_max_m_s2", p.acc_std_max_m_s2),
        ],
    )?;
    let n = time_s.len();
    let pa = Prefix::new(acc_m_s2);
    let pg = Prefix::new(gyr_rad_s);
    let half = p.window_s / 2.0;
    let mut is_static = vec![false; n];
    let (mut lo, mut hi) = (0usize, 0usize);
    for k in 0..n {
        while time_s[lo] < time_s[k] - half {
            lo += 1;
        }
        while hi < n && time_s[hi] <= time_s[k] + half {
            hi += 1;
        }
        // A window cut short by the recording's ends is not trusted.
        let full = time_s[k] - half >= time_s[0] && time_s[k] + half <= time_s[n - 1];
        if full && hi - lo >= 3 {
            is_static[k] = max3(&pa.std(lo, hi)) <= p.acc_std_max_m_s2
                && max3(&pg.std(lo, hi)) <= p.gyr_std_max_rad_s;
        }
    }
    let mut out = Vec::new();
    let mut k = 0;
    while k < n {
        if !is_static[k] {
            k += 1;
            continue;
        }
        let start = k;
        while k < n && is_static[k] {
            k += 1;
        }
        let duration_s = time_s[k - 1] - time_s[start];
        if duration_s >= p.min_duration_s {
            let (ma, sa) = mean_std3(&acc_m_s2[start..k]);
            let (mg, _) = mean_std3(&gyr_rad_s[start..k]);
            out.push(Segment {
                start,
                stop: k,
                duration_s,
                mean_acc_m_s2: ma,
                mean_gyr_rad_s: mg,
                std_acc_m_s2: sa,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_still_parts_between_turns() {
        // 0–5 s still, 5–7 s turning about x, 7–12 s still in the new pose.
        let t: Vec<f64> = (0..1200).map(|k| k as f64 / 100.0).collect();
        let angle = |x: f64| {
            if x < 5.0 {
                0.0
            } else if x < 7.0 {
                (x - 5.0) / 2.0 * std::f64::consts::FRAC_PI_2
            } else {
                std::f64::consts::FRAC_PI_2
            }
        };
        let acc: Vec<[f64; 3]> = t
            .iter()
            .map(|&x| [0.0, 9.8 * angle(x).sin(), 9.8 * angle(x).cos()])
            .collect();
        let gyr: Vec<[f64; 3]> = t
            .iter()
            .map(|&x| [if (5.0..7.0).contains(&x) { -0.785 } else { 0.0 }, 0.0, 0.0])
            .collect();
        let segs = static_segments(&t, &gyr, &acc, &SegmentParams::default()).unwrap();
        assert_eq!(segs.len(), 2, "{segs:?}");
        assert!(
            (segs[0].mean_acc_m_s2[2] - 9.8).abs() < 1e-9
                && (segs[1].mean_acc_m_s2[1] - 9.8).abs() < 1e-9
        );
        assert!(time_s_of(&t, segs[0].stop) <= 5.0 && time_s_of(&t, segs[1].start) >= 7.0);
    }

    fn time_s_of(t: &[f64], k: usize) -> f64 {
        t[k.min(t.len() - 1)]
    }
}
