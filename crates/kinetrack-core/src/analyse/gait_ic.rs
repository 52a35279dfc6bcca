//! Initial contacts (heel strikes) from a trunk / lower-back sensor.
//!
//! At each heel strike the trunk is decelerated downwards: the vertical (earth-frame) specific
//! force rises to its step maximum during loading response, within ~0.1 s of the contact
//! (Zijlstra & Hof 2003; the same event McCamley's and Ionescu's detectors find after
//! integrating and differentiating). So: rotate the accelerometer into ENU with the orientation,
//! subtract gravity, low-pass zero-phase on a uniform grid (irregular device timing allowed),
//! take the peaks, and keep only peaks in runs of steps — isolated peaks (sitting down, a bump)
//! are not gait. Then the person's own step period fills what the fixed thresholds miss: inside
//! a run, a step interval of `gap_fill_ratio` (1.7) times the local median step or more hides a
//! contact (a missed one doubles the interval), and the most prominent weaker peak in the middle
//! of that interval is taken. The gyroscope is checked (units) but not needed by the method.

use serde::{Deserialize, Serialize};

use super::features::median;
use super::gait_signal::{find_peaks, lowpass_zero_phase, prominence, to_uniform_grid};
use crate::error::{check, Error, Result};
use crate::nav::checks::positive;
use crate::quat;
use crate::GRAVITY_M_S2;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IcParams {
    /// Low-pass cut-off of the vertical acceleration; above the step rate (≤ 2.5 Hz), below
    /// the heel-strike transients that split one contact into several peaks.
    pub cutoff_hz: f64,
    /// A contact peak must reach this vertical acceleration above gravity.
    pub min_peak_m_s2: f64,
    /// ... and stand this far above the trough between it and its neighbours.
    pub min_prominence_m_s2: f64,
    /// Shortest step (240 steps/min is faster than anyone walks).
    pub min_step_s: f64,
    /// Longest step inside a run; a longer pause ends the run.
    pub max_step_s: f64,
    /// Runs with fewer contacts are discarded (not gait).
    pub min_contacts_in_run: usize,
    /// A step interval inside a run at least this many times the median of its neighbours (up
    /// to 5 on each side) holds a missed contact: halfway between one step (1) and two (2),
    /// leaning to two for the variability of impaired gait.
    pub gap_fill_ratio: f64,
    /// The contact filled in such an interval must stand this far above its surroundings.
    pub gap_fill_min_prominence_m_s2: f64,
    /// ... and lie in the middle of the interval, no nearer either neighbour than this fraction.
    pub gap_fill_margin: f64,
}

impl Default for IcParams {
    fn default() -> Self {
        IcParams {
            cutoff_hz: 3.0,
            min_peak_m_s2: 0.2,
            min_prominence_m_s2: 0.8,
            min_step_s: 0.25,
            max_step_s: 1.6,
            min_contacts_in_run: 6,
            gap_fill_ratio: 1.7,
            gap_fill_min_prominence_m_s2: 0.2,
            gap_fill_margin: 0.35,
        }
    }
}

impl IcParams {
    pub fn validate(&self) -> Result<()> {
        positive("IcParams.cutoff_hz", self.cutoff_hz)?;
        positive("IcParams.min_step_s", self.min_step_s)?;
        positive("IcParams.max_step_s", self.max_step_s)?;
        if !self.min_peak_m_s2.is_finite()
            || !self.min_prominence_m_s2.is_finite()
            || self.min_prominence_m_s2 < 0.0
        {
            return Err(Error::value(
                "IcParams.min_peak_m_s2 / min_prominence_m_s2 must be finite (prominence ≥ 0)",
            ));
        }
        if !(self.gap_fill_ratio.is_finite() && self.gap_fill_ratio > 1.0) {
            return Err(Error::value(format!(
                "IcParams.gap_fill_ratio must exceed 1; got {}",
                self.gap_fill_ratio
            )));
        }
        if !(self.gap_fill_min_prominence_m_s2.is_finite()
            && self.gap_fill_min_prominence_m_s2 >= 0.0)
        {
            return Err(Error::value(
                "IcParams.gap_fill_min_prominence_m_s2 must be finite and ≥ 0",
            ));
        }
        if !(self.gap_fill_margin >= 0.0 && self.gap_fill_margin < 0.5) {
            return Err(Error::value(format!(
                "IcParams.gap_fill_margin must be in [0, 0.5); got {}",
                self.gap_fill_margin
            )));
        }
        if self.max_step_s <= self.min_step_s {
            return Err(Error::value(format!(
                "IcParams.max_step_s ({}) must exceed min_step_s ({})",
                self.max_step_s, self.min_step_s
            )));
        }
        Ok(())
    }
}

/// Checks shared by the gait analyses: one row per sample, finite, increasing time, rad/s,
/// unit quaternions.
pub fn check_inputs(
    time_s: &[f64],
    acc_m_s2: &[[f64; 3]],
    gyr_rad_s: &[[f64; 3]],
    quat_: &[[f64; 4]],
) -> Result<()> {
    check::same_len("time_s", time_s.len(), "acc_m_s2", acc_m_s2.len())?;
    check::same_len("time_s", time_s.len(), "gyr_rad_s", gyr_rad_s.len())?;
    check::same_len("time_s", time_s.len(), "quat", quat_.len())?;
    check::increasing_time(time_s)?;
    check::finite3("acc_m_s2", acc_m_s2)?;
    check::finite3("gyr_rad_s", gyr_rad_s)?;
    check::gyro_units_rad_s("gyr_rad_s", gyr_rad_s)?;
    check_unit_quats(quat_)?;
    // Specific force in g would read ≈ 1 at rest: catch it before it silently finds no steps.
    if !acc_m_s2.is_empty() {
        let mean_norm = acc_m_s2.iter().map(quat::vnorm).sum::<f64>() / acc_m_s2.len() as f64;
        if mean_norm < 3.0 {
            return Err(Error::value(format!(
                "acc_m_s2 has a mean magnitude of {mean_norm:.2}: that looks like g, not m/s²; multiply by 9.80665"
            )));
        }
    }
    Ok(())
}

/// Every row a unit quaternion (within 1e-3).
pub fn check_unit_quats(quat_: &[[f64; 4]]) -> Result<()> {
    if let Some(i) = quat_.iter().position(|q| {
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        !n.is_finite() || (n - 1.0).abs() > 1e-3
    }) {
        return Err(Error::value(format!(
            "quat row {i} is not a unit quaternion: {:?}",
            quat_[i]
        )));
    }
    Ok(())
}

/// Vertical (ENU z) acceleration minus gravity, m/s².
pub fn vertical_acc_m_s2(acc_m_s2: &[[f64; 3]], quat_: &[[f64; 4]]) -> Vec<f64> {
    acc_m_s2
        .iter()
        .zip(quat_)
        .map(|(a, q)| quat::rotate(&quat::normalize(q), a)[2] - GRAVITY_M_S2)
        .collect()
}

/// Initial contacts (sample indices, increasing) of a trunk / lower-back sensor.
pub fn detect_initial_contacts(
    time_s: &[f64],
    acc_m_s2: &[[f64; 3]],
    gyr_rad_s: &[[f64; 3]],
    quat_: &[[f64; 4]], /* sensor→ENU */
    params: &IcParams,
) -> Result<Vec<usize>> {
    params.validate()?;
    check_inputs(time_s, acc_m_s2, gyr_rad_s, quat_)?;
    if time_s.len() < 3 {
        return Ok(Vec::new());
    }
    let av = vertical_acc_m_s2(acc_m_s2, quat_);
    let (t0, dt, grid) = to_uniform_grid(time_s, &av);
    let smooth = lowpass_zero_phase(&grid, params.cutoff_hz, dt);
    let min_dist = ((params.min_step_s / dt).round() as usize).max(1);
    // A contact's prominence is judged within one longest step on each side (its own step
    // cycle), which keeps detection local: a chunked stream finds the contacts of one run.
    let prom_w = ((params.max_step_s / dt).round() as usize).max(1);
    let peaks = find_peaks(
        &smooth,
        params.min_peak_m_s2,
        params.min_prominence_m_s2,
        min_dist,
        prom_w,
    );
    let peak_t: Vec<f64> = peaks.iter().map(|&k| t0 + k as f64 * dt).collect();
    let mut kept = keep_runs(&peak_t, params.max_step_s, params.min_contacts_in_run);
    let weak = find_peaks(
        &smooth,
        f64::NEG_INFINITY,
        params.gap_fill_min_prominence_m_s2,
        min_dist,
        prom_w,
    );
    let weak_t: Vec<f64> = weak.iter().map(|&k| t0 + k as f64 * dt).collect();
    let weak_p: Vec<f64> = weak
        .iter()
        .map(|&k| prominence(&smooth, k, prom_w))
        .collect();
    fill_gaps(&mut kept, &weak_t, &weak_p, params);
    let mut out: Vec<usize> = kept.iter().map(|&t| nearest_index(time_s, t)).collect();
    out.dedup();
    Ok(out)
}

/// The times that belong to runs of at least `min_len` with gaps no longer than `max_gap_s`.
fn keep_runs(t: &[f64], max_gap_s: f64, min_len: usize) -> Vec<f64> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..=t.len() {
        if i == t.len() || t[i] - t[i - 1] > max_gap_s {
            if i - start >= min_len {
                out.extend_from_slice(&t[start..i]);
            }
            start = i;
        }
    }
    out
}

/// Fill missed contacts inside runs (see the module comment): `t` increasing contact times,
/// `cand_t` / `cand_prom` the weaker candidate peaks.
fn fill_gaps(t: &mut Vec<f64>, cand_t: &[f64], cand_prom: &[f64], p: &IcParams) {
    const SIDE: usize = 5;
    let mut i = 0;
    while i + 1 < t.len() {
        let gap = t[i + 1] - t[i];
        if gap <= p.max_step_s {
            let lo = i.saturating_sub(SIDE);
            let hi = (i + 1 + SIDE).min(t.len() - 1);
            let mut nb: Vec<f64> = (lo..hi)
                .filter(|&k| k != i)
                .map(|k| t[k + 1] - t[k])
                .filter(|&d| d <= p.max_step_s)
                .collect();
            if nb.len() >= 2 && gap >= p.gap_fill_ratio * median(&mut nb) {
                let (a, b) = (
                    t[i] + p.gap_fill_margin * gap,
                    t[i + 1] - p.gap_fill_margin * gap,
                );
                let from = cand_t.partition_point(|&x| x <= a);
                let best = (from..cand_t.len())
                    .take_while(|&k| cand_t[k] < b)
                    .max_by(|&x, &y| cand_prom[x].total_cmp(&cand_prom[y]));
                if let Some(k) = best {
                    // Re-examine the first half (its median now includes the new contact).
                    t.insert(i + 1, cand_t[k]);
                    continue;
                }
            }
        }
        i += 1;
    }
}

fn nearest_index(time_s: &[f64], t: f64) -> usize {
    let i = time_s.partition_point(|&x| x < t);
    if i == 0 {
        0
    } else if i >= time_s.len() {
        time_s.len() - 1
    } else if t - time_s[i - 1] <= time_s[i] - t {
        i - 1
    } else {
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A level walk: vertical specific force g + A·cos(2π f (t − t_ic)) peaks at every contact.
    fn walk(
        fs: f64,
        dur_s: f64,
        step_hz: f64,
        amp: f64,
        start_s: f64,
        stop_s: f64,
    ) -> (Vec<f64>, Vec<[f64; 3]>, Vec<f64>) {
        let n = (dur_s * fs) as usize;
        let t: Vec<f64> = (0..n).map(|i| i as f64 / fs).collect();
        let acc = t
            .iter()
            .map(|&x| {
                let w = if x >= start_s && x <= stop_s {
                    amp * (2.0 * std::f64::consts::PI * step_hz * (x - start_s)).cos()
                } else {
                    0.0
                };
                [0.0, 0.0, GRAVITY_M_S2 + w]
            })
            .collect();
        let mut ics = Vec::new();
        let mut x = start_s;
        while x <= stop_s + 1e-9 {
            ics.push(x);
            x += 1.0 / step_hz;
        }
        (t, acc, ics)
    }

    #[test]
    fn finds_every_step_of_a_synthetic_walk_and_nothing_at_rest() {
        let (t, acc, ics) = walk(100.0, 30.0, 1.8, 2.0, 5.0, 25.0);
        let gyr = vec![[0.0; 3]; t.len()];
        let q = vec![[1.0, 0.0, 0.0, 0.0]; t.len()];
        let found = detect_initial_contacts(&t, &acc, &gyr, &q, &IcParams::default()).unwrap();
        // The edges of the walk are half-steps after filtering; interior contacts all found.
        assert!(
            found.len() >= ics.len() - 2 && found.len() <= ics.len(),
            "{} vs {}",
            found.len(),
            ics.len()
        );
        // The first and last contact sit on the truncated edge of the signal: looser there.
        for (k, &i) in found.iter().enumerate() {
            let d = ics
                .iter()
                .map(|&r| (r - t[i]).abs())
                .fold(f64::INFINITY, f64::min);
            let tol = if k == 0 || k + 1 == found.len() {
                0.1
            } else {
                0.02
            };
            assert!(d < tol, "contact at {} s is {d} s from truth", t[i]);
        }
        assert!(found.iter().all(|&i| t[i] > 4.7 && t[i] < 25.3));
    }

    #[test]
    fn irregular_thesis_timing_gives_the_same_steps() {
        let (t, acc, ics) = walk(100.0, 30.0, 1.8, 2.0, 5.0, 25.0);
        // Keep an irregular ≈30 Hz subset.
        let keep: Vec<usize> = (0..t.len()).filter(|i| i % 3 == 0 || i % 7 == 0).collect();
        let t2: Vec<f64> = keep.iter().map(|&i| t[i]).collect();
        let a2: Vec<[f64; 3]> = keep.iter().map(|&i| acc[i]).collect();
        let g2 = vec![[0.0; 3]; t2.len()];
        let q2 = vec![[1.0, 0.0, 0.0, 0.0]; t2.len()];
        let found = detect_initial_contacts(&t2, &a2, &g2, &q2, &IcParams::default()).unwrap();
        assert!(found.len() >= ics.len() - 2 && found.len() <= ics.len());
        for (k, &i) in found.iter().enumerate() {
            let d = ics
                .iter()
                .map(|&r| (r - t2[i]).abs())
                .fold(f64::INFINITY, f64::min);
            let tol = if k == 0 || k + 1 == found.len() {
                0.1
            } else {
                0.04
            };
            assert!(d < tol, "{d}");
        }
    }

    #[test]
    fn a_sensor_upside_down_is_handled_by_the_orientation() {
        let (t, acc, ics) = walk(100.0, 20.0, 2.0, 2.0, 3.0, 17.0);
        // Sensor rotated 180° about x: it reads minus the vertical in its z; q maps it back.
        let acc_s: Vec<[f64; 3]> = acc.iter().map(|a| [a[0], -a[1], -a[2]]).collect();
        let q = vec![[0.0, 1.0, 0.0, 0.0]; t.len()];
        let gyr = vec![[0.0; 3]; t.len()];
        let found = detect_initial_contacts(&t, &acc_s, &gyr, &q, &IcParams::default()).unwrap();
        assert!(found.len() >= ics.len() - 2);
    }

    #[test]
    fn a_weak_step_inside_a_walk_is_filled_from_the_step_period() {
        // Steps at 0.5 s; the contact at 15 s has a weak impact (a turn, a shuffle): its peak
        // stands ~0.5 m/s² above its neighbours' troughs, under min_prominence but above the
        // gap-fill prominence.
        let (t, mut acc, ics) = walk(100.0, 30.0, 2.0, 2.0, 5.0, 25.0);
        for (x, a) in t.iter().zip(acc.iter_mut()) {
            if (x - 15.0).abs() < 0.25 {
                a[2] = GRAVITY_M_S2 + (a[2] - GRAVITY_M_S2) * 0.15 - 1.55;
            }
        }
        let gyr = vec![[0.0; 3]; t.len()];
        let q = vec![[1.0, 0.0, 0.0, 0.0]; t.len()];
        let no_fill = IcParams {
            gap_fill_ratio: 1e9,
            ..IcParams::default()
        };
        let without = detect_initial_contacts(&t, &acc, &gyr, &q, &no_fill).unwrap();
        assert!(
            without.iter().all(|&i| (t[i] - 15.0).abs() > 0.1),
            "the weak step is found without filling"
        );
        let with = detect_initial_contacts(&t, &acc, &gyr, &q, &IcParams::default()).unwrap();
        assert_eq!(with.len(), without.len() + 1);
        assert!(with.iter().any(|&i| (t[i] - 15.0).abs() < 0.05));
        assert!(with.len() >= ics.len() - 2 && with.len() <= ics.len());
    }

    #[test]
    fn isolated_bumps_are_not_steps() {
        let fs = 100.0;
        let t: Vec<f64> = (0..2000).map(|i| i as f64 / fs).collect();
        let acc: Vec<[f64; 3]> = t
            .iter()
            .map(|&x| {
                let bump = if (x - 5.0).abs() < 0.2 || (x - 12.0).abs() < 0.2 {
                    3.0
                } else {
                    0.0
                };
                [0.0, 0.0, GRAVITY_M_S2 + bump]
            })
            .collect();
        let gyr = vec![[0.0; 3]; t.len()];
        let q = vec![[1.0, 0.0, 0.0, 0.0]; t.len()];
        assert!(
            detect_initial_contacts(&t, &acc, &gyr, &q, &IcParams::default())
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn bad_input_is_named() {
        let t = vec![0.0, 0.01, 0.01];
        let a = vec![[0.0, 0.0, 9.8]; 3];
        let g = vec![[0.0; 3]; 3];
        let q = vec![[1.0, 0.0, 0.0, 0.0]; 3];
        let e = detect_initial_contacts(&t, &a, &g, &q, &IcParams::default()).unwrap_err();
        assert!(e.message.contains("time"), "{}", e.message);
        let t = vec![0.0, 0.01, 0.02];
        let e = detect_initial_contacts(&t, &a[..2], &g, &q, &IcParams::default()).unwrap_err();
        assert!(e.message.contains("acc_m_s2"));
        let ag = vec![[0.0, 0.0, 1.0]; 3];
        let e = detect_initial_contacts(&t, &ag, &g, &q, &IcParams::default()).unwrap_err();
        assert!(e.message.contains("looks like g"));
        let qb = vec![[2.0, 0.0, 0.0, 0.0]; 3];
        let e = detect_initial_contacts(&t, &a, &g, &qb, &IcParams::default()).unwrap_err();
        assert!(e.message.contains("unit quaternion"));
        let gd = vec![[0.0, 90.0, 0.0]; 3];
        assert!(detect_initial_contacts(&t, &a, &gd, &q, &IcParams::default()).is_err());
        let p = IcParams {
            max_step_s: 0.1,
            ..IcParams::default()
        };
        assert!(detect_initial_contacts(&t, &a, &g, &q, &p).is_err());
    }

    #[test]
    fn empty_input_has_no_contacts() {
        assert!(
            detect_initial_contacts(&[], &[], &[], &[], &IcParams::default())
                .unwrap()
                .is_empty()
        );
    }
}
