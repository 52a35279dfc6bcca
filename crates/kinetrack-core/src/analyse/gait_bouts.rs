//! Walking bouts from initial contacts and their temporal parameters, after the Mobilise-D
//! definitions: a bout is a run of contacts with no break of `max_break_s` (3 s) or longer and
//! at least `min_strides` (4) strides. Contacts alternate feet, so a stride is two steps
//! (contact i to i + 2) and left/right is not needed for asymmetry: odd against even steps.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoutParams {
    /// A pause this long or longer ends the bout (Mobilise-D: breaks < 3 s).
    pub max_break_s: f64,
    /// Fewer strides is not a walking bout (Mobilise-D: ≥ 4).
    pub min_strides: usize,
}

impl Default for BoutParams {
    fn default() -> Self {
        BoutParams {
            max_break_s: 3.0,
            min_strides: 4,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bout {
    /// Index range into the contacts: `first_ic..=last_ic`.
    pub first_ic: usize,
    pub last_ic: usize,
    pub start_s: f64,
    pub end_s: f64,
    pub duration_s: f64,
    /// Steps of the bout as the Mobilise-D / INDIP reference counts them: its contacts
    /// without the terminal one (after which the walker stands; that foot does not lift off
    /// again), i.e. the number of step intervals.
    pub n_steps: usize,
    pub n_strides: usize,
    /// Mobilise-D / INDIP bout cadence, steps/min: the mean over the strides (contact i to
    /// i + 2) of 120 / stride duration (on the reference's own contacts it gives the INDIP
    /// `Cadence` of the healthy mobgap lab bouts within 1.6 spm, 5 of 8 to 0.01). Not 60 / mean step time:
    /// a pause inside the bout weighs one stride, not its whole duration.
    pub cadence_spm: f64,
    pub step_time_mean_s: f64,
    /// Coefficient of variation of step time, %.
    pub step_time_cv_pct: f64,
    pub stride_time_mean_s: f64,
    pub stride_time_cv_pct: f64,
    /// |mean odd − mean even step time| / mean step time, %.
    pub step_time_asymmetry_pct: f64,
}

/// Walking bouts of increasing contact times.
pub fn walking_bouts(ic_time_s: &[f64], params: &BoutParams) -> Result<Vec<Bout>> {
    if !(params.max_break_s.is_finite() && params.max_break_s > 0.0) {
        return Err(Error::value(format!(
            "BoutParams.max_break_s must be positive; got {}",
            params.max_break_s
        )));
    }
    if let Some(i) = ic_time_s.iter().position(|t| !t.is_finite()) {
        return Err(Error::value(format!("contact time {i} is not finite")));
    }
    if let Some(i) = ic_time_s.windows(2).position(|w| !(w[1] > w[0])) {
        return Err(Error::time(format!(
            "contact times must increase; contact {} at {} s follows {} s",
            i + 1,
            ic_time_s[i + 1],
            ic_time_s[i]
        )));
    }
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..=ic_time_s.len() {
        if i == ic_time_s.len() || ic_time_s[i] - ic_time_s[i - 1] >= params.max_break_s {
            if i > start {
                let last = i - 1;
                let n_ic = last - start + 1;
                if n_ic >= 3 && n_ic - 2 >= params.min_strides {
                    out.push(describe(ic_time_s, start, last));
                }
            }
            start = i;
        }
    }
    Ok(out)
}

/// Distance, speed and stride length of each bout from per-step lengths (step-and-heading,
/// `nav::pdr`, in time order): the steps whose [start, end] lie inside the bout's
/// [start_s, end_s].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoutLength {
    /// Sum of the bout's step lengths, m (NaN when it has none).
    pub distance_m: f64,
    /// distance / duration, m/s — what `bench position` compares with a reference bout speed.
    pub walking_speed_m_s: f64,
    /// Twice the mean step length, m.
    pub stride_length_m: f64,
    /// Steps with a length.
    pub n_length_steps: usize,
    /// Of those, steps whose samples reached the accelerometer's range (their excursion, and
    /// so their length, is cut).
    pub n_clipped_steps: usize,
}

pub fn bout_lengths(
    bout_start_s: &[f64],
    bout_end_s: &[f64],
    step_start_s: &[f64],
    step_end_s: &[f64],
    step_length_m: &[f64],
    step_clipped: &[bool],
) -> Result<Vec<BoutLength>> {
    if bout_start_s.len() != bout_end_s.len() {
        return Err(Error::shape(format!(
            "bout_start_s has {} values, bout_end_s {}",
            bout_start_s.len(),
            bout_end_s.len()
        )));
    }
    let n = step_start_s.len();
    if step_end_s.len() != n || step_length_m.len() != n || step_clipped.len() != n {
        return Err(Error::shape(format!(
            "per-step columns differ in length: start {n}, end {}, length {}, clipped {}",
            step_end_s.len(),
            step_length_m.len(),
            step_clipped.len()
        )));
    }
    for (name, v) in [
        ("bout_start_s", bout_start_s),
        ("bout_end_s", bout_end_s),
        ("step_start_s", step_start_s),
        ("step_end_s", step_end_s),
    ] {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::value(format!("{name}[{i}] is not finite")));
        }
    }
    if let Some(i) = (0..bout_start_s.len()).find(|&i| bout_end_s[i] < bout_start_s[i]) {
        return Err(Error::value(format!("bout {i} ends before it starts")));
    }
    if let Some(i) = (1..n).find(|&i| step_start_s[i] < step_start_s[i - 1]) {
        return Err(Error::time(format!("step_start_s decreases at step {i}")));
    }
    const TOL_S: f64 = 1e-9;
    Ok(bout_start_s
        .iter()
        .zip(bout_end_s)
        .map(|(&a, &b)| {
            let (mut sum, mut k, mut clipped) = (0.0, 0usize, 0usize);
            let first = step_start_s.partition_point(|x| *x < a - TOL_S);
            for i in (first..n).take_while(|&i| step_start_s[i] <= b + TOL_S) {
                if step_end_s[i] <= b + TOL_S && step_length_m[i].is_finite() {
                    sum += step_length_m[i];
                    k += 1;
                    clipped += step_clipped[i] as usize;
                }
            }
            let dur = b - a;
            let (dist, stride) = if k > 0 {
                (sum, 2.0 * sum / k as f64)
            } else {
                (f64::NAN, f64::NAN)
            };
            BoutLength {
                distance_m: dist,
                walking_speed_m_s: if dur > 0.0 { dist / dur } else { f64::NAN },
                stride_length_m: stride,
                n_length_steps: k,
                n_clipped_steps: clipped,
            }
        })
        .collect())
}

fn mean_cv(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, 100.0 * var.sqrt() / m)
}

fn describe(t: &[f64], first: usize, last: usize) -> Bout {
    let ic = &t[first..=last];
    let steps: Vec<f64> = ic.windows(2).map(|w| w[1] - w[0]).collect();
    let strides: Vec<f64> = ic.windows(3).map(|w| w[2] - w[0]).collect();
    let (step_m, step_cv) = mean_cv(&steps);
    let (stride_m, stride_cv) = mean_cv(&strides);
    let odd: Vec<f64> = steps.iter().step_by(2).copied().collect();
    let even: Vec<f64> = steps.iter().skip(1).step_by(2).copied().collect();
    let asym = 100.0 * (mean_cv(&odd).0 - mean_cv(&even).0).abs() / step_m;
    Bout {
        first_ic: first,
        last_ic: last,
        start_s: ic[0],
        end_s: ic[ic.len() - 1],
        duration_s: ic[ic.len() - 1] - ic[0],
        n_steps: ic.len() - 1,
        n_strides: ic.len() - 2,
        cadence_spm: strides.iter().map(|d| 120.0 / d).sum::<f64>() / strides.len() as f64,
        step_time_mean_s: step_m,
        step_time_cv_pct: step_cv,
        stride_time_mean_s: stride_m,
        stride_time_cv_pct: stride_cv,
        step_time_asymmetry_pct: asym,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_bouts_split_by_a_long_pause_and_a_short_run_dropped() {
        // 10 steps at 0.5 s, pause 5 s, 8 steps alternating 0.4 / 0.6 s, pause, 4 contacts.
        let mut t: Vec<f64> = (0..10).map(|i| i as f64 * 0.5).collect();
        let mut x = 4.5 + 5.0;
        for k in 0..8 {
            t.push(x);
            x += if k % 2 == 0 { 0.4 } else { 0.6 };
        }
        for k in 0..4 {
            t.push(40.0 + k as f64 * 0.5);
        }
        let b = walking_bouts(&t, &BoutParams::default()).unwrap();
        assert_eq!(b.len(), 2);
        assert_eq!((b[0].first_ic, b[0].last_ic, b[0].n_strides), (0, 9, 8));
        // 10 contacts, the last one terminal: 9 steps.
        assert_eq!((b[0].n_steps, b[1].n_steps), (9, 7));
        assert!((b[0].cadence_spm - 120.0).abs() < 1e-9);
        assert!(b[0].step_time_cv_pct.abs() < 1e-9 && b[0].step_time_asymmetry_pct.abs() < 1e-9);
        // Every stride is 0.4 + 0.6 s: 120 spm (60 / mean step time would say 123.5).
        assert!((b[1].cadence_spm - 120.0).abs() < 1e-9);
        // Odd steps 0.4, even 0.6 (one fewer): asymmetry = 0.2 / mean.
        let mean = (4.0 * 0.4 + 3.0 * 0.6) / 7.0;
        assert!((b[1].step_time_asymmetry_pct - 100.0 * 0.2 / mean).abs() < 1e-9);
        assert!((b[1].stride_time_mean_s - 1.0).abs() < 1e-9 && b[1].stride_time_cv_pct < 1e-6);
    }

    #[test]
    fn cadence_is_the_mean_stride_cadence_as_the_reference_defines_it() {
        // Steps 0.5 s with one 2.5-s pause in the middle: strides 1.0 (×3), 3.0 (×2), 1.0 (×3).
        let mut t: Vec<f64> = (0..5).map(|i| i as f64 * 0.5).collect();
        t.extend((0..5).map(|i| 2.0 + 2.5 + i as f64 * 0.5));
        let b = walking_bouts(&t, &BoutParams::default()).unwrap();
        assert_eq!(b.len(), 1);
        let want = (6.0 * 120.0 / 1.0 + 2.0 * 120.0 / 3.0) / 8.0;
        assert!(
            (b[0].cadence_spm - want).abs() < 1e-9,
            "{}",
            b[0].cadence_spm
        );
        // 60 / mean step time would be 60 / (6.5 / 9) = 83 spm.
        assert!((60.0 / b[0].step_time_mean_s - 60.0 * 9.0 / 6.5).abs() < 1e-9);
    }

    #[test]
    fn a_pause_just_under_three_seconds_stays_in_the_bout() {
        let mut t: Vec<f64> = (0..6).map(|i| i as f64 * 0.5).collect();
        t.extend((0..6).map(|i| 2.5 + 2.99 + i as f64 * 0.5));
        assert_eq!(walking_bouts(&t, &BoutParams::default()).unwrap().len(), 1);
    }

    #[test]
    fn unordered_contacts_are_refused() {
        assert!(walking_bouts(&[0.0, 1.0, 0.5], &BoutParams::default()).is_err());
        assert!(walking_bouts(&[], &BoutParams::default())
            .unwrap()
            .is_empty());
    }
    #[test]
    fn bout_lengths_sum_the_steps_inside_each_bout() {
        // Steps of 0.7 m every 0.5 s from 0 to 5 s; bouts [0, 2] (4 steps) and [10, 12] (none).
        let s0: Vec<f64> = (0..10).map(|i| i as f64 * 0.5).collect();
        let s1: Vec<f64> = s0.iter().map(|x| x + 0.5).collect();
        let len = vec![0.7; 10];
        let mut clip = vec![false; 10];
        clip[1] = true;
        let b = bout_lengths(&[0.0, 10.0], &[2.0, 12.0], &s0, &s1, &len, &clip).unwrap();
        assert_eq!((b[0].n_length_steps, b[0].n_clipped_steps), (4, 1));
        assert!(
            (b[0].distance_m - 2.8).abs() < 1e-12 && (b[0].walking_speed_m_s - 1.4).abs() < 1e-12
        );
        assert!((b[0].stride_length_m - 1.4).abs() < 1e-12);
        assert!(
            b[1].distance_m.is_nan() && b[1].walking_speed_m_s.is_nan() && b[1].n_length_steps == 0
        );
        assert!(bout_lengths(&[2.0], &[1.0], &s0, &s1, &len, &clip).is_err());
        assert!(bout_lengths(&[0.0], &[1.0], &s0, &s1[..3], &len, &clip).is_err());
        assert!(bout_lengths(&[f64::NAN], &[1.0], &s0, &s1, &len, &clip).is_err());
    }
}
