//! Zero-velocity detector that adapts to gait speed with one parameter set.
//!
//! The statistic is SHOE's (Skog et al., IEEE TBME 2010): over a short centred window,
//! `T = mean(|a − g·ā/|ā||² / σa² + |ω|² / σω²)` — how far the foot is from "still, feeling only
//! gravity". A fixed threshold on `T` fails across speeds because running stance is far less still
//! than walking stance. Every stride has exactly one stance, so the detector uses a stride-periodic
//! prior instead: within a context window longer than one stride, a sample is stance if its
//! `log T` lies in the lowest `alpha` fraction of the window's `log T` range (min to max). Two
//! absolute bounds keep the physics: below `floor` a sensor is still whatever the context
//! (standing), above `ceiling` it is moving whatever the context (a trial without stance has none).
//! The range is capped at `max_range` (the minimum counts as at least max / `max_range`), so a
//! context reaching into standing does not put the threshold below the running stances beside it.
//!
//! Streaming latency: half the statistic window plus half the context window.

use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

use crate::error::Result;
use crate::nav::checks;
use crate::quat::{vnorm, Vec3};
use crate::GRAVITY_M_S2;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectorParams {
    /// Centred window of the SHOE statistic, s.
    pub window_s: f64,
    /// Accelerometer tolerance of the statistic, m/s².
    pub sigma_acc_m_s2: f64,
    /// Gyroscope tolerance of the statistic, rad/s.
    pub sigma_gyr_rad_s: f64,
    /// Context window (longer than the slowest stride), s.
    pub context_s: f64,
    /// Fraction of the context's log-statistic range, from its minimum, counted as stance.
    pub alpha: f64,
    /// Statistic below which a sample is always stance.
    pub floor: f64,
    /// Statistic above which a sample is never stance.
    pub ceiling: f64,
    /// Stance runs shorter than this are dropped, s.
    pub min_stance_s: f64,
    /// Largest ratio between the context's maximum and minimum statistic the threshold is
    /// placed in (0: unlimited). Where a context holds standing (T ≈ 0.01–1) beside running
    /// swings (T ≈ 10⁴), the full range puts the threshold below the short running stances next
    /// to the standing; capping the range at the moving part keeps them. In ordinary walking
    /// (stance T ≈ 1–2) the cap binds as well: the threshold is then relative to the context's
    /// peak, `max / max_range^(1 − alpha)`.
    #[serde(default)]
    pub max_range: f64,
}

impl Default for DetectorParams {
    fn default() -> Self {
        DetectorParams {
            window_s: 0.1,
            sigma_acc_m_s2: 0.5,
            sigma_gyr_rad_s: 0.1,
            context_s: 2.5,
            alpha: 0.3,
            floor: 1.0,
            ceiling: 2000.0,
            min_stance_s: 0.02,
            max_range: 1000.0,
        }
    }
}

impl DetectorParams {
    pub fn validate(&self) -> Result<()> {
        checks::positive("window_s", self.window_s)?;
        checks::positive("sigma_acc_m_s2", self.sigma_acc_m_s2)?;
        checks::positive("sigma_gyr_rad_s", self.sigma_gyr_rad_s)?;
        checks::positive("context_s", self.context_s)?;
        checks::positive("alpha", self.alpha)?;
        checks::positive("floor", self.floor)?;
        checks::positive("ceiling", self.ceiling)?;
        if !(self.max_range == 0.0 || self.max_range > 1.0) || !self.max_range.is_finite() {
            return Err(crate::Error::value(format!(
                "max_range must be 0 (unlimited) or > 1; got {}",
                self.max_range
            )));
        }
        if self.ceiling <= self.floor || self.alpha >= 1.0 {
            return Err(crate::Error::value(format!(
                "detector needs floor < ceiling and 0 < alpha < 1; got floor {}, ceiling {}, alpha {}",
                self.floor, self.ceiling, self.alpha
            )));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    pub stance: Vec<bool>,
    /// Truly still (statistic below `floor`): where a zero-angular-rate update is valid. A foot
    /// in walking stance still rolls, so stance alone would teach the filter a wrong gyro bias.
    pub still: Vec<bool>,
    pub statistic: Vec<f64>,
    /// Natural log of the adaptive threshold per sample (`exp` it for the threshold itself).
    pub log_threshold: Vec<f64>,
}

impl Detection {
    pub fn threshold(&self) -> Vec<f64> {
        self.log_threshold.iter().map(|v| v.exp()).collect()
    }
}

/// SHOE statistic per sample over a centred window of `window_s`, from prefix sums (O(N)).
pub fn statistic(time_s: &[f64], gyr: &[Vec3], acc: &[Vec3], p: &DetectorParams) -> Vec<f64> {
    let n = time_s.len();
    let mut s_a = vec![[0.0; 3]; n + 1];
    let mut s_a2 = vec![0.0; n + 1];
    let mut s_w2 = vec![0.0; n + 1];
    for k in 0..n {
        for j in 0..3 {
            s_a[k + 1][j] = s_a[k][j] + acc[k][j];
        }
        s_a2[k + 1] = s_a2[k] + acc[k].iter().map(|v| v * v).sum::<f64>();
        s_w2[k + 1] = s_w2[k] + gyr[k].iter().map(|v| v * v).sum::<f64>();
    }
    let half = 0.5 * p.window_s;
    let (mut lo, mut hi) = (0usize, 0usize);
    let g = GRAVITY_M_S2;
    (0..n)
        .map(|k| {
            while time_s[lo] < time_s[k] - half {
                lo += 1;
            }
            while hi < n && time_s[hi] <= time_s[k] + half {
                hi += 1;
            }
            let w = (hi - lo) as f64;
            let sa = [
                s_a[hi][0] - s_a[lo][0],
                s_a[hi][1] - s_a[lo][1],
                s_a[hi][2] - s_a[lo][2],
            ];
            // Σ|a − g u|² with u = Σa/|Σa| is Σ|a|² − 2g|Σa| + W g².
            let acc_term = (s_a2[hi] - s_a2[lo]) - 2.0 * g * vnorm(&sa) + w * g * g;
            let gyr_term = s_w2[hi] - s_w2[lo];
            let t = (acc_term.max(0.0) / (p.sigma_acc_m_s2 * p.sigma_acc_m_s2)
                + gyr_term / (p.sigma_gyr_rad_s * p.sigma_gyr_rad_s))
                / w;
            t.max(1e-12)
        })
        .collect()
}

/// Stance (zero-velocity) flags per sample with the adaptive threshold.
pub fn detect(time_s: &[f64], gyr: &[Vec3], acc: &[Vec3], p: &DetectorParams) -> Result<Detection> {
    checks::imu(time_s, gyr, acc)?;
    p.validate()?;
    let stat = statistic(time_s, gyr, acc, p);
    let n = stat.len();
    let half = 0.5 * p.context_s;
    let (lf, lc) = (p.floor.ln(), p.ceiling.ln());
    let lr = if p.max_range > 0.0 {
        p.max_range.ln()
    } else {
        f64::INFINITY
    };
    // Sliding min and max of T over the centred context (monotonic deques). The threshold lies
    // at `alpha` of the way from min to max in log T; the logarithm is monotonic, so the deques
    // order T itself and logarithms are taken only when the window's min or max sample changes
    // (every few samples), not for every sample — they were most of the detector's time.
    let mut qmin: VecDeque<usize> = VecDeque::new();
    let mut qmax: VecDeque<usize> = VecDeque::new();
    let mut hi = 0usize;
    let mut threshold = vec![0.0; n];
    let mut stance = vec![false; n];
    let (mut last, mut th, mut th_t) = ((usize::MAX, usize::MAX), 0.0, 0.0);
    for k in 0..n {
        while hi < n && time_s[hi] <= time_s[k] + half {
            while qmin.back().is_some_and(|&j| stat[j] >= stat[hi]) {
                qmin.pop_back();
            }
            qmin.push_back(hi);
            while qmax.back().is_some_and(|&j| stat[j] <= stat[hi]) {
                qmax.pop_back();
            }
            qmax.push_back(hi);
            hi += 1;
        }
        while qmin.front().is_some_and(|&j| time_s[j] < time_s[k] - half) {
            qmin.pop_front();
        }
        while qmax.front().is_some_and(|&j| time_s[j] < time_s[k] - half) {
            qmax.pop_front();
        }
        let ext = (
            *qmin.front().expect("window holds sample k"),
            *qmax.front().expect("window holds sample k"),
        );
        if ext != last {
            let hi_v = stat[ext.1].ln();
            let lo_v = stat[ext.0].ln().max(hi_v - lr);
            th = (lo_v + p.alpha * (hi_v - lo_v)).clamp(lf, lc);
            th_t = th.exp();
            last = ext;
        }
        threshold[k] = th;
        stance[k] = stat[k] <= th_t;
    }
    drop_short_runs(time_s, &mut stance, p.min_stance_s);
    let mut still: Vec<bool> = stat.iter().map(|v| *v <= p.floor).collect();
    drop_short_runs(time_s, &mut still, p.min_stance_s);
    Ok(Detection {
        stance,
        still,
        statistic: stat,
        log_threshold: threshold,
    })
}

fn drop_short_runs(time_s: &[f64], stance: &mut [bool], min_s: f64) {
    let n = stance.len();
    let mut k = 0;
    while k < n {
        if !stance[k] {
            k += 1;
            continue;
        }
        let start = k;
        while k < n && stance[k] {
            k += 1;
        }
        if time_s[k - 1] - time_s[start] < min_s {
            stance[start..k].iter_mut().for_each(|s| *s = false);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(swing_rate_rad_s: f64) -> (Vec<f64>, Vec<Vec3>, Vec<Vec3>, Vec<bool>) {
        // 1 s strides: 0.4 s still, 0.6 s rotating about y (sin-shaped), at 200 Hz.
        let mut t = vec![];
        let (mut g, mut a, mut truth) = (vec![], vec![], vec![]);
        for k in 0..1000 {
            let tk = k as f64 / 200.0;
            let ph = tk % 1.0;
            let moving = ph >= 0.4;
            let w = if moving {
                swing_rate_rad_s * (std::f64::consts::PI * (ph - 0.4) / 0.6).sin()
            } else {
                0.0
            };
            t.push(tk);
            g.push([0.0, w, 0.0]);
            a.push([if moving { 3.0 * w } else { 0.0 }, 0.0, GRAVITY_M_S2]);
            truth.push(!moving);
        }
        (t, g, a, truth)
    }

    #[test]
    fn stance_is_found_at_walking_and_running_intensities() {
        for rate in [3.0, 15.0] {
            let (t, g, a, truth) = trial(rate);
            let d = detect(&t, &g, &a, &DetectorParams::default()).unwrap();
            let agree = d.stance.iter().zip(&truth).filter(|(x, y)| x == y).count();
            assert!(agree as f64 / t.len() as f64 > 0.9, "rate {rate}: {agree}");
            // Every stance of the truth has detected samples in its middle.
            for s in 0..5 {
                assert!(d.stance[s * 200 + 40], "stride {s} rate {rate}");
            }
        }
    }

    /// Running strides whose stances still rock (0.5 rad/s), then standing (0.01 rad/s): the
    /// contexts that reach into the standing span 10⁶ in T. Without the range cap the threshold
    /// falls to the floor there and the last running stances are lost; with it they are kept.
    #[test]
    fn running_stances_next_to_standing_are_kept_by_the_range_cap() {
        let (mut t, mut g, mut a, _) = trial(15.0);
        for (k, w) in g.iter_mut().enumerate() {
            if w[1] == 0.0 {
                w[0] = 0.5 * (k as f64 * 0.7).sin();
            }
        }
        for k in 1000..1600 {
            t.push(k as f64 / 200.0);
            g.push([0.01 * (k as f64 * 1.3).sin(), 0.0, 0.0]);
            a.push([0.0, 0.0, GRAVITY_M_S2]);
        }
        // Mid-stance of the last stride before the standing (t = 4.2 s).
        let last = 4 * 200 + 40;
        let uncapped = DetectorParams {
            max_range: 0.0,
            ..DetectorParams::default()
        };
        let d0 = detect(&t, &g, &a, &uncapped).unwrap();
        assert!(
            !d0.stance[last],
            "the uncapped threshold was expected to miss it"
        );
        let d = detect(&t, &g, &a, &DetectorParams::default()).unwrap();
        for s in 0..5 {
            assert!(d.stance[s * 200 + 40], "stride {s}");
        }
        assert!(d.stance[1300], "standing");
        // No swing sample becomes stance.
        for k in 0..1000 {
            if g[k][1] != 0.0 && (k % 200) > 100 && (k % 200) < 180 {
                assert!(!d.stance[k], "swing sample {k}");
            }
        }
    }

    #[test]
    fn continuous_fast_rotation_has_no_stance() {
        let t: Vec<f64> = (0..600).map(|k| k as f64 / 200.0).collect();
        let g: Vec<Vec3> = t
            .iter()
            .map(|x| [0.0, 0.0, 6.0 + (5.0 * x).sin()])
            .collect();
        let a: Vec<Vec3> = t
            .iter()
            .map(|x| [4.0 * (7.0 * x).cos(), 0.0, GRAVITY_M_S2])
            .collect();
        let d = detect(&t, &g, &a, &DetectorParams::default()).unwrap();
        assert!(d.stance.iter().all(|s| !s));
    }
}
