//! Sleep from a body-worn accelerometer: the sleep period time window (time in bed) per night,
//! sleep and wake within it, and the rest-activity rhythm.
//!
//! Everything works on a uniform grid of epochs (5 s by default) that the caller lays from a
//! known origin; empty epochs (no samples, non-wear) are NaN.
//!
//! - Sleep period (SPT window), per caller-given window (noon to noon, local time):
//!   * trunk-worn sensors: rest = the trunk lying (posture epochs of the activity analysis);
//!   * wrist-worn sensors: HDCZA (van Hees et al. 2018): absolute change of the 5-s median
//!     angle-z between successive epochs, its rolling 5-min median, rest where that is below
//!     the window's 10th percentile × 15, the threshold clamped to 0.13–0.50°.
//!
//!   Rest runs longer than 30 min are candidate blocks, blocks less than 60 min apart are
//!   merged, and the longest merged block is the night's sleep period.
//! - Sleep / wake within it: sustained inactivity (van Hees et al. 2015): an epoch is still
//!   when the posture changes by at most 5° from the previous one (wrist: angle-z; trunk: the
//!   angle between the epochs' gravity directions, which a turn in bed changes but angle-z of
//!   a lower-back sensor barely does); runs of still epochs of at least 5 min are sleep.
//! - Rest-activity rhythm (Witting et al. 1990) on hourly or minute values: interdaily
//!   stability IS, intradaily variability IV, and from the mean daily profile the least active
//!   5 h (L5), the most active 10 h (M10) and the relative amplitude RA = (M10−L5)/(M10+L5).

use serde::{Deserialize, Serialize};

use super::features::{angle, median};
use crate::error::{Error, Result};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SleepParams {
    pub epoch_s: f64,
    /// Rolling median of the HDCZA angle change.
    pub rolling_s: f64,
    pub hdcza_percentile: f64,
    pub hdcza_multiplier: f64,
    pub hdcza_min_deg: f64,
    pub hdcza_max_deg: f64,
    /// Rest runs shorter than this are not candidate sleep blocks.
    pub min_block_s: f64,
    /// Candidate blocks closer than this are merged.
    pub max_gap_s: f64,
    /// Sustained inactivity: largest posture change of a still epoch, and the shortest still run.
    pub still_deg: f64,
    pub still_min_s: f64,
}

impl Default for SleepParams {
    fn default() -> Self {
        SleepParams {
            epoch_s: 5.0,
            rolling_s: 300.0,
            hdcza_percentile: 10.0,
            hdcza_multiplier: 15.0,
            hdcza_min_deg: 0.13,
            hdcza_max_deg: 0.50,
            min_block_s: 1800.0,
            max_gap_s: 3600.0,
            still_deg: 5.0,
            still_min_s: 300.0,
        }
    }
}

impl SleepParams {
    fn check(&self) -> Result<()> {
        let pos = [
            ("epoch_s", self.epoch_s),
            ("rolling_s", self.rolling_s),
            ("hdcza_multiplier", self.hdcza_multiplier),
            ("min_block_s", self.min_block_s),
            ("still_min_s", self.still_min_s),
        ];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::value(format!(
                    "SleepParams.{name} must be finite and > 0; got {v}"
                )));
            }
        }
        if !(0.0..=100.0).contains(&self.hdcza_percentile) {
            return Err(Error::value(format!(
                "SleepParams.hdcza_percentile must be within 0..=100; got {}",
                self.hdcza_percentile
            )));
        }
        if !(self.hdcza_min_deg >= 0.0 && self.hdcza_max_deg >= self.hdcza_min_deg) {
            return Err(Error::value(format!(
                "SleepParams needs 0 ≤ hdcza_min_deg ≤ hdcza_max_deg; got {} / {}",
                self.hdcza_min_deg, self.hdcza_max_deg
            )));
        }
        if !(self.max_gap_s >= 0.0 && self.still_deg >= 0.0) {
            return Err(Error::value(
                "SleepParams.max_gap_s and still_deg must be ≥ 0",
            ));
        }
        Ok(())
    }

    fn epochs(&self, s: f64) -> usize {
        (s / self.epoch_s).round().max(1.0) as usize
    }
}

/// Per-epoch posture features on the grid `origin_s + k·epoch_s`, k < n_epochs.
#[derive(Debug, Clone, PartialEq)]
pub struct EpochAngles {
    /// Median over the epoch's samples of angle-z, atan(a_z / √(a_x² + a_y²)), degrees.
    pub angle_z_deg: Vec<f64>,
    /// Mean specific force direction (unit vector; NaN when the epoch is empty).
    pub gravity: Vec<[f64; 3]>,
}

/// Angle-z and gravity direction per epoch from samples (time non-decreasing, finite).
pub fn epoch_angles(
    time_s: &[f64],
    acc_m_s2: &[[f64; 3]],
    origin_s: f64,
    epoch_s: f64,
    n_epochs: usize,
) -> Result<EpochAngles> {
    if time_s.len() != acc_m_s2.len() {
        return Err(Error::shape(format!(
            "time_s has {} samples but acc_m_s2 {}",
            time_s.len(),
            acc_m_s2.len()
        )));
    }
    if !(epoch_s.is_finite() && epoch_s > 0.0 && origin_s.is_finite()) {
        return Err(Error::value(format!(
            "epoch_s must be > 0 and origin_s finite; got {epoch_s} / {origin_s}"
        )));
    }
    if let Some(i) = (1..time_s.len()).find(|&i| !(time_s[i] >= time_s[i - 1])) {
        return Err(Error::time(format!(
            "time_s must not decrease and be finite (sample {i}: {} after {})",
            time_s[i],
            time_s[i - 1]
        )));
    }
    let mut out = EpochAngles {
        angle_z_deg: vec![f64::NAN; n_epochs],
        gravity: vec![[f64::NAN; 3]; n_epochs],
    };
    let mut i = 0;
    let mut buf = Vec::new();
    while i < time_s.len() {
        let k = ((time_s[i] - origin_s) / epoch_s).floor();
        let mut j = i;
        while j < time_s.len() && ((time_s[j] - origin_s) / epoch_s).floor() == k {
            j += 1;
        }
        if k >= 0.0 && (k as usize) < n_epochs {
            buf.clear();
            let mut s = [0.0; 3];
            for a in &acc_m_s2[i..j] {
                buf.push(a[2].atan2((a[0] * a[0] + a[1] * a[1]).sqrt()).to_degrees());
                for c in 0..3 {
                    s[c] += a[c];
                }
            }
            let n = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
            let e = k as usize;
            out.angle_z_deg[e] = median(&mut buf);
            if n > 0.0 && n.is_finite() {
                out.gravity[e] = [s[0] / n, s[1] / n, s[2] / n];
            }
        }
        i = j;
    }
    Ok(out)
}

/// Posture change from the previous epoch, degrees (NaN when either epoch is empty): |Δ angle-z|
/// without gravity directions, else the angle between the directions.
pub fn posture_change_deg(angle_z_deg: &[f64], gravity: Option<&[[f64; 3]]>) -> Vec<f64> {
    let n = angle_z_deg.len();
    let mut out = vec![f64::NAN; n];
    for i in 1..n {
        out[i] = match gravity {
            None => (angle_z_deg[i] - angle_z_deg[i - 1]).abs(),
            Some(g) => {
                if g[i][0].is_finite() && g[i - 1][0].is_finite() {
                    angle(&g[i], &g[i - 1]).to_degrees()
                } else {
                    f64::NAN
                }
            }
        };
    }
    out
}

/// Centred rolling median of `window` values, NaN skipped (NaN where the window has none).
fn rolling_median(x: &[f64], window: usize) -> Vec<f64> {
    let half = window / 2;
    let mut buf = Vec::with_capacity(window + 1);
    (0..x.len())
        .map(|i| {
            buf.clear();
            let lo = i.saturating_sub(half);
            let hi = (i + window - half).min(x.len());
            buf.extend(x[lo..hi].iter().copied().filter(|v| v.is_finite()));
            median(&mut buf)
        })
        .collect()
}

/// Linear-interpolated percentile (numpy's default) of the finite values; NaN if none.
pub fn percentile(x: &[f64], p: f64) -> f64 {
    let mut v: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let pos = p / 100.0 * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// HDCZA rest flags of one window's angle-z (degrees per epoch) and the threshold used.
pub fn hdcza_rest(angle_z_deg: &[f64], p: &SleepParams) -> Result<(Vec<bool>, f64)> {
    p.check()?;
    let change = posture_change_deg(angle_z_deg, None);
    let roll = rolling_median(&change, p.epochs(p.rolling_s));
    let thr = (percentile(&roll, p.hdcza_percentile) * p.hdcza_multiplier)
        .clamp(p.hdcza_min_deg, p.hdcza_max_deg);
    let rest = roll.iter().map(|&v| v.is_finite() && v < thr).collect();
    Ok((rest, thr))
}

/// Runs of true of at least `min_len`, merged when less than `max_gap` apart: [start, end).
pub fn rest_blocks(rest: &[bool], min_len: usize, max_gap: usize) -> Vec<(usize, usize)> {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut i = 0;
    while i < rest.len() {
        if rest[i] {
            let a = i;
            while i < rest.len() && rest[i] {
                i += 1;
            }
            if i - a >= min_len {
                runs.push((a, i));
            }
        } else {
            i += 1;
        }
    }
    let mut merged: Vec<(usize, usize)> = Vec::new();
    for r in runs {
        match merged.last_mut() {
            Some(last) if r.0 - last.1 < max_gap => last.1 = r.1,
            _ => merged.push(r),
        }
    }
    merged
}

/// Sustained-inactivity sleep flags: still runs (change ≤ still_deg) of at least still_min_s.
pub fn sustained_inactivity(change_deg: &[f64], p: &SleepParams) -> Vec<bool> {
    let still: Vec<bool> = change_deg
        .iter()
        .map(|&c| c.is_finite() && c <= p.still_deg)
        .collect();
    let mut sleep = vec![false; still.len()];
    for (a, b) in rest_blocks(&still, p.epochs(p.still_min_s), 0) {
        sleep[a..b].iter_mut().for_each(|s| *s = true);
    }
    sleep
}

/// One night's sleep period and the sleep within it; times are seconds from the grid origin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Night {
    /// Index of the caller's window.
    pub window: usize,
    /// Start of the sleep period (GGIR's sleep onset; time in bed for a trunk sensor).
    pub bedtime_s: f64,
    /// End of the sleep period.
    pub wake_s: f64,
    pub time_in_bed_s: f64,
    pub total_sleep_s: f64,
    /// total_sleep_s / time_in_bed_s.
    pub efficiency: f64,
    /// First sleep epoch after the bedtime, minus the bedtime.
    pub sleep_latency_s: f64,
    /// Wake between the first and the last sleep epoch of the period.
    pub waso_s: f64,
    /// Wake runs between the first and the last sleep epoch.
    pub awakenings: usize,
    /// HDCZA threshold of the window (NaN for the lying rule).
    pub threshold_deg: f64,
}

/// The night of each window `[a, b)` (epoch positions) with a sleep period: rest from `lying`
/// (1 lying, 0 not, NaN unknown) when given, else HDCZA on angle-z; sleep / wake within it from
/// the posture change (gravity directions when given, else angle-z).
pub fn nights(
    angle_z_deg: &[f64],
    gravity: Option<&[[f64; 3]]>,
    lying: Option<&[f64]>,
    windows: &[(usize, usize)],
    p: &SleepParams,
) -> Result<Vec<Night>> {
    p.check()?;
    let n = angle_z_deg.len();
    if gravity.is_some_and(|g| g.len() != n) || lying.is_some_and(|l| l.len() != n) {
        return Err(Error::shape(
            "angle_z_deg, gravity and lying must have one value per epoch",
        ));
    }
    let change = posture_change_deg(angle_z_deg, gravity);
    let asleep = sustained_inactivity(&change, p);
    let mut out = Vec::new();
    for (w, &(a, b)) in windows.iter().enumerate() {
        if !(a <= b && b <= n) {
            return Err(Error::value(format!(
                "window {w} ({a}, {b}) is not within the {n} epochs"
            )));
        }
        let (rest, thr) = match lying {
            Some(l) => (l[a..b].iter().map(|&v| v > 0.5).collect(), f64::NAN),
            None => hdcza_rest(&angle_z_deg[a..b], p)?,
        };
        let blocks = rest_blocks(&rest, p.epochs(p.min_block_s), p.epochs(p.max_gap_s));
        let Some(&(s, e)) = blocks.iter().max_by_key(|(s, e)| (e - s, usize::MAX - s)) else {
            continue;
        };
        let (s, e) = (a + s, a + e);
        let sl = &asleep[s..e];
        let first = sl.iter().position(|&x| x);
        let last = sl.iter().rposition(|&x| x);
        let tst = sl.iter().filter(|&&x| x).count();
        let (mut waso, mut awakenings) = (0usize, 0usize);
        if let (Some(f), Some(l)) = (first, last) {
            for i in f..=l {
                if !sl[i] {
                    waso += 1;
                    if sl[i - 1] {
                        awakenings += 1;
                    }
                }
            }
        }
        let ep = p.epoch_s;
        let tib = (e - s) as f64 * ep;
        out.push(Night {
            window: w,
            bedtime_s: s as f64 * ep,
            wake_s: e as f64 * ep,
            time_in_bed_s: tib,
            total_sleep_s: tst as f64 * ep,
            efficiency: tst as f64 * ep / tib,
            sleep_latency_s: first.map_or(f64::NAN, |f| f as f64 * ep),
            waso_s: waso as f64 * ep,
            awakenings,
            threshold_deg: thr,
        });
    }
    Ok(out)
}

/// Rest-activity rhythm of values on a regular grid starting at a local midnight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rhythm {
    pub is: f64,
    pub iv: f64,
    pub ra: f64,
    pub l5: f64,
    /// Start of L5 in the mean daily profile, hours after midnight.
    pub l5_start_h: f64,
    pub m10: f64,
    pub m10_start_h: f64,
    /// Values that count (finite).
    pub n_values: usize,
}

/// IS, IV (Witting 1990) and L5 / M10 / RA of the mean daily profile (circular: a window may
/// run over midnight) of `values`, `per_day` values a day (24 hourly, 1440 minute), NaN
/// skipped. Needs at least two days of finite values.
pub fn rest_activity(values: &[f64], per_day: usize) -> Result<Rhythm> {
    if per_day == 0 || !per_day.is_multiple_of(24) {
        return Err(Error::value(format!(
            "per_day must be a positive multiple of 24; got {per_day}"
        )));
    }
    let fin: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let n = fin.len();
    if n < 2 * per_day {
        return Err(Error::value(format!(
            "the rest-activity rhythm needs two days of values ({}); got {n}",
            2 * per_day
        )));
    }
    let mean = fin.iter().sum::<f64>() / n as f64;
    let var: f64 = fin.iter().map(|v| (v - mean).powi(2)).sum();
    let (mut sum, mut cnt) = (vec![0.0; per_day], vec![0usize; per_day]);
    for (i, &v) in values.iter().enumerate() {
        if v.is_finite() {
            sum[i % per_day] += v;
            cnt[i % per_day] += 1;
        }
    }
    let profile: Vec<f64> = sum
        .iter()
        .zip(&cnt)
        .map(|(s, &c)| if c > 0 { s / c as f64 } else { f64::NAN })
        .collect();
    let between: f64 = profile
        .iter()
        .zip(&cnt)
        .filter(|(_, &c)| c > 0)
        .map(|(m, _)| (m - mean).powi(2))
        .sum();
    let (mut d2, mut pairs) = (0.0, 0usize);
    for w in values.windows(2) {
        if w[0].is_finite() && w[1].is_finite() {
            d2 += (w[1] - w[0]).powi(2);
            pairs += 1;
        }
    }
    let is = if var > 0.0 {
        n as f64 * between / (per_day as f64 * var)
    } else {
        f64::NAN
    };
    let iv = if var > 0.0 && pairs > 0 {
        n as f64 * d2 / (pairs as f64 * var)
    } else {
        f64::NAN
    };
    let per_h = per_day / 24;
    let window_mean = |start: usize, len: usize| -> f64 {
        let vals: Vec<f64> = (start..start + len)
            .map(|i| profile[i % per_day])
            .filter(|v| v.is_finite())
            .collect();
        if 3 * vals.len() < 2 * len {
            f64::NAN
        } else {
            vals.iter().sum::<f64>() / vals.len() as f64
        }
    };
    let extreme = |len: usize, lowest: bool| -> (f64, f64) {
        let mut best = (f64::NAN, f64::NAN);
        for s in 0..per_day {
            let m = window_mean(s, len);
            if m.is_finite()
                && (best.0.is_nan() || (lowest && m < best.0) || (!lowest && m > best.0))
            {
                best = (m, s as f64 / per_h as f64);
            }
        }
        best
    };
    let (l5, l5_start_h) = extreme(5 * per_h, true);
    let (m10, m10_start_h) = extreme(10 * per_h, false);
    Ok(Rhythm {
        is,
        iv,
        ra: (m10 - l5) / (m10 + l5),
        l5,
        l5_start_h,
        m10,
        m10_start_h,
        n_values: n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_merge_short_gaps_only() {
        let mut r = vec![false; 100];
        r[10..30].iter_mut().for_each(|v| *v = true);
        r[35..50].iter_mut().for_each(|v| *v = true);
        r[70..72].iter_mut().for_each(|v| *v = true);
        assert_eq!(rest_blocks(&r, 10, 6), vec![(10, 50)]);
        assert_eq!(rest_blocks(&r, 10, 5), vec![(10, 30), (35, 50)]);
    }

    #[test]
    fn square_wave_rhythm_is_perfectly_stable() {
        // 3 days of hourly values: 0 from 00 to 08, 100 otherwise.
        let v: Vec<f64> = (0..72)
            .map(|i| if i % 24 < 8 { 0.0 } else { 100.0 })
            .collect();
        let r = rest_activity(&v, 24).unwrap();
        assert!((r.is - 1.0).abs() < 1e-12);
        assert_eq!(r.l5, 0.0);
        assert_eq!(r.m10, 100.0);
        assert_eq!(r.ra, 1.0);
        // 5 jumps of 100 over 71 pairs; variance sum = 72·(100²·(8/24)(16/24)).
        let iv = 72.0 * 5.0 * 1e4 / (71.0 * 72.0 * 1e4 * 2.0 / 9.0);
        assert!((r.iv - iv).abs() < 1e-12, "{} vs {iv}", r.iv);
    }

    #[test]
    fn lying_night_found_across_midnight() {
        // 1-min epochs over 36 h from noon: lying 23:00–07:00.
        let p = SleepParams {
            epoch_s: 60.0,
            ..Default::default()
        };
        let n = 36 * 60;
        let lying: Vec<f64> = (0..n)
            .map(|i| {
                let h = 12.0 + i as f64 / 60.0;
                if (23.0..31.0).contains(&h) {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let az = vec![0.0; n];
        let nt = nights(&az, None, Some(&lying), &[(0, 24 * 60)], &p).unwrap();
        assert_eq!(nt.len(), 1);
        assert_eq!(nt[0].bedtime_s, 11.0 * 3600.0);
        assert_eq!(nt[0].wake_s, 19.0 * 3600.0);
        assert_eq!(nt[0].total_sleep_s, nt[0].time_in_bed_s);
    }

    #[test]
    fn bad_input_is_refused() {
        assert!(rest_activity(&[1.0; 30], 24).is_err());
        assert!(rest_activity(&[1.0; 48], 7).is_err());
        let p = SleepParams {
            epoch_s: -1.0,
            ..Default::default()
        };
        assert!(hdcza_rest(&[0.0; 10], &p).is_err());
        assert!(epoch_angles(&[1.0, 0.0], &[[0.0; 3]; 2], 0.0, 5.0, 2).is_err());
    }
}
