//! Turns from the yaw rate of a trunk / lower-back sensor (El-Gohary et al. 2014, as Mobilise-D
//! uses it): the angular velocity about the earth vertical, low-passed at 0.5 Hz so the
//! step-to-step trunk rotation (≈ 1 Hz, tens of °/s) averages out; a turn is a stretch where the
//! smoothed rate stays above 5 °/s and peaks at 15 °/s or more, lasts 0.5–10 s and turns the
//! body by at least 45°. Its angle is the integral of the unsmoothed yaw rate over the stretch
//! (smoothing would shift angle out of it). Turns of the same direction closer than 0.05 s are
//! one turn.

use serde::{Deserialize, Serialize};

use super::gait_signal::{lowpass_zero_phase, to_uniform_grid};
use crate::error::{check, Error, Result};
use crate::nav::checks::positive;
use crate::quat;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TurnParams {
    /// Low-pass cut-off of the yaw rate (below the step rate).
    pub cutoff_hz: f64,
    /// A turn's smoothed yaw rate must reach this.
    pub min_peak_rate_deg_s: f64,
    /// A turn spans the samples where the smoothed yaw rate is at least this.
    pub bound_rate_deg_s: f64,
    /// Same-direction turns closer than this are merged.
    pub min_gap_s: f64,
    pub min_duration_s: f64,
    pub max_duration_s: f64,
    /// Smallest |turn angle| that is a turn (Mobilise-D: 45°).
    pub min_angle_deg: f64,
}

impl Default for TurnParams {
    fn default() -> Self {
        TurnParams {
            cutoff_hz: 0.5,
            min_peak_rate_deg_s: 15.0,
            bound_rate_deg_s: 5.0,
            min_gap_s: 0.05,
            min_duration_s: 0.5,
            max_duration_s: 10.0,
            min_angle_deg: 45.0,
        }
    }
}

impl TurnParams {
    pub fn validate(&self) -> Result<()> {
        let pos = |name: &str, v: f64| positive(&format!("TurnParams.{name}"), v);
        pos("cutoff_hz", self.cutoff_hz)?;
        pos("min_peak_rate_deg_s", self.min_peak_rate_deg_s)?;
        pos("bound_rate_deg_s", self.bound_rate_deg_s)?;
        pos("max_duration_s", self.max_duration_s)?;
        if !(self.min_gap_s.is_finite()
            && self.min_gap_s >= 0.0
            && self.min_duration_s.is_finite()
            && self.min_duration_s >= 0.0)
        {
            return Err(Error::value(
                "TurnParams.min_gap_s and min_duration_s must be finite and ≥ 0",
            ));
        }
        if !(self.min_angle_deg.is_finite() && self.min_angle_deg >= 0.0) {
            return Err(Error::value(
                "TurnParams.min_angle_deg must be finite and ≥ 0",
            ));
        }
        if self.bound_rate_deg_s > self.min_peak_rate_deg_s {
            return Err(Error::value(format!(
                "TurnParams.bound_rate_deg_s ({}) must not exceed min_peak_rate_deg_s ({})",
                self.bound_rate_deg_s, self.min_peak_rate_deg_s
            )));
        }
        if self.max_duration_s <= self.min_duration_s {
            return Err(Error::value(
                "TurnParams.max_duration_s must exceed min_duration_s",
            ));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Turn {
    pub start_s: f64,
    pub end_s: f64,
    pub duration_s: f64,
    /// Signed: positive counter-clockwise seen from above (a left turn), ENU z-up.
    pub angle_deg: f64,
    /// Largest |smoothed yaw rate| in the turn.
    pub peak_rate_deg_s: f64,
}

/// Per walking bout: how many turns have their midpoint inside it, and their mean duration
/// and mean |angle| (NaN without turns).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoutTurns {
    pub n_turns: usize,
    pub duration_mean_s: f64,
    pub angle_mean_deg: f64,
}

/// Turns of a trunk / lower-back sensor, in time order. `quat_` is sensor→ENU.
pub fn detect_turns(
    time_s: &[f64],
    gyr_rad_s: &[[f64; 3]],
    quat_: &[[f64; 4]],
    params: &TurnParams,
) -> Result<Vec<Turn>> {
    params.validate()?;
    check::same_len("time_s", time_s.len(), "gyr_rad_s", gyr_rad_s.len())?;
    check::same_len("time_s", time_s.len(), "quat", quat_.len())?;
    check::increasing_time(time_s)?;
    check::finite3("gyr_rad_s", gyr_rad_s)?;
    check::gyro_units_rad_s("gyr_rad_s", gyr_rad_s)?;
    super::gait_ic::check_unit_quats(quat_)?;
    if time_s.len() < 3 {
        return Ok(Vec::new());
    }
    let yaw: Vec<f64> = gyr_rad_s
        .iter()
        .zip(quat_)
        .map(|(w, q)| quat::rotate(&quat::normalize(q), w)[2].to_degrees())
        .collect();
    let (t0, dt, grid) = to_uniform_grid(time_s, &yaw);
    let smooth = lowpass_zero_phase(&grid, params.cutoff_hz, dt);

    // Stretches above the bound rate, one direction each (the rate cannot change sign without
    // dropping below the bound): [first, last] grid indices.
    let mut spans: Vec<(usize, usize, f64)> = Vec::new();
    let mut i = 0;
    while i < smooth.len() {
        if smooth[i].abs() >= params.bound_rate_deg_s {
            let sign = smooth[i].signum();
            let mut j = i;
            while j + 1 < smooth.len() && smooth[j + 1] * sign >= params.bound_rate_deg_s {
                j += 1;
            }
            spans.push((i, j, sign));
            i = j + 1;
        } else {
            i += 1;
        }
    }
    // Only stretches that peak at min_peak_rate are turns; then merge same-direction neighbours.
    let peak = |a: usize, b: usize| smooth[a..=b].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let spans: Vec<(usize, usize, f64)> = spans
        .into_iter()
        .filter(|&(a, b, _)| peak(a, b) >= params.min_peak_rate_deg_s)
        .collect();
    let mut merged: Vec<(usize, usize, f64)> = Vec::new();
    for s in spans {
        match merged.last_mut() {
            Some(m) if m.2 == s.2 && (s.0 - m.1) as f64 * dt < params.min_gap_s => m.1 = s.1,
            _ => merged.push(s),
        }
    }
    let mut out = Vec::new();
    for (a, b, _) in merged {
        // The stretch covers the sample intervals from a to b + 1 (inclusive end sample).
        let b1 = (b + 1).min(grid.len() - 1);
        let angle: f64 = (a..b1).map(|k| 0.5 * (grid[k] + grid[k + 1]) * dt).sum();
        let duration = (b1 - a) as f64 * dt;
        if duration < params.min_duration_s
            || duration > params.max_duration_s
            || angle.abs() < params.min_angle_deg
        {
            continue;
        }
        out.push(Turn {
            start_s: t0 + a as f64 * dt,
            end_s: t0 + b1 as f64 * dt,
            duration_s: duration,
            angle_deg: angle,
            peak_rate_deg_s: peak(a, b),
        });
    }
    Ok(out)
}

/// Turn count and means per bout (bouts given by start and end times).
pub fn turns_per_bout(
    turns: &[Turn],
    bout_start_s: &[f64],
    bout_end_s: &[f64],
) -> Result<Vec<BoutTurns>> {
    check::same_len(
        "bout_start_s",
        bout_start_s.len(),
        "bout_end_s",
        bout_end_s.len(),
    )?;
    // A NaN time would match no bout and drop the turn unseen; reversed times give a midpoint
    // and duration that mean nothing.
    for (i, t) in turns.iter().enumerate() {
        if !(t.start_s.is_finite()
            && t.end_s.is_finite()
            && t.duration_s.is_finite()
            && t.angle_deg.is_finite())
        {
            return Err(Error::value(format!(
                "turn {i}: start_s, end_s, duration_s and angle_deg must be finite; got {}, {}, {}, {}",
                t.start_s, t.end_s, t.duration_s, t.angle_deg
            )));
        }
        if t.end_s < t.start_s {
            return Err(Error::time(format!(
                "turn {i} ends ({} s) before it starts ({} s)",
                t.end_s, t.start_s
            )));
        }
    }
    for (i, (&s, &e)) in bout_start_s.iter().zip(bout_end_s).enumerate() {
        if !(s.is_finite() && e.is_finite()) {
            return Err(Error::value(format!(
                "bout {i}: bout_start_s and bout_end_s must be finite; got {s}, {e}"
            )));
        }
        if e < s {
            return Err(Error::time(format!(
                "bout {i} ends ({e} s) before it starts ({s} s)"
            )));
        }
    }
    Ok(bout_start_s
        .iter()
        .zip(bout_end_s)
        .map(|(&s, &e)| {
            let inside: Vec<&Turn> = turns
                .iter()
                .filter(|t| {
                    (0.5 * (t.start_s + t.end_s)) >= s && (0.5 * (t.start_s + t.end_s)) <= e
                })
                .collect();
            let n = inside.len();
            let mean = |f: fn(&Turn) -> f64| {
                if n == 0 {
                    f64::NAN
                } else {
                    inside.iter().map(|t| f(t)).sum::<f64>() / n as f64
                }
            };
            BoutTurns {
                n_turns: n,
                duration_mean_s: mean(|t| t.duration_s),
                angle_mean_deg: mean(|t| t.angle_deg.abs()),
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Yaw rate (°/s) of a walk: trunk rotation at the stride rate (±12 °/s at 0.9 Hz) plus
    /// turns (centre s, duration s, angle °) with a raised-cosine rate profile.
    fn yaw_rate(t: f64, turns: &[(f64, f64, f64)]) -> f64 {
        let mut w = 12.0 * (2.0 * PI * 0.9 * t).sin();
        for &(c, d, a) in turns {
            if (t - c).abs() < d / 2.0 {
                // ∫ (a/d)(1 + cos(2π(t−c)/d)) dt over d = a.
                w += a / d * (1.0 + (2.0 * PI * (t - c) / d).cos());
            }
        }
        w
    }

    fn walk(
        turns: &[(f64, f64, f64)],
        keep: impl Fn(usize) -> bool,
    ) -> (Vec<f64>, Vec<[f64; 3]>, Vec<[f64; 4]>) {
        let t: Vec<f64> = (0..6000)
            .filter(|&i| keep(i))
            .map(|i| i as f64 / 100.0)
            .collect();
        // Sensor tilted 20° about x: its z is not vertical, the orientation maps it back.
        let h = 10.0f64.to_radians();
        let q = [h.cos(), h.sin(), 0.0, 0.0];
        let qc = [q[0], -q[1], -q[2], -q[3]];
        let gyr: Vec<[f64; 3]> = t
            .iter()
            .map(|&x| quat::rotate(&qc, &[0.0, 0.0, yaw_rate(x, turns).to_radians()]))
            .collect();
        let quats = vec![q; t.len()];
        (t, gyr, quats)
    }

    const TURNS: [(f64, f64, f64); 3] = [(10.0, 2.0, 90.0), (25.0, 3.0, -180.0), (45.0, 1.5, 60.0)];

    fn check_found(found: &[Turn], tol_deg: f64) {
        assert_eq!(found.len(), 3, "{found:?}");
        for (f, &(c, d, a)) in found.iter().zip(TURNS.iter()) {
            assert!(
                (f.angle_deg - a).abs() < tol_deg,
                "angle {} vs {a}",
                f.angle_deg
            );
            assert!(
                ((f.start_s + f.end_s) / 2.0 - c).abs() < 0.3,
                "centre {f:?} vs {c}"
            );
            // The bounds sit where the smoothed rate crosses 5 °/s: near the nominal ends.
            assert!(
                f.duration_s > 0.5 * d && f.duration_s < 2.5 * d,
                "{f:?} vs {d}"
            );
        }
    }

    #[test]
    fn finds_known_turns_with_their_angles_and_ignores_trunk_sway() {
        // Plus a 20° drift over 4 s (5 °/s): not a turn.
        let mut turns = TURNS.to_vec();
        turns.push((35.0, 4.0, 20.0));
        let (t, g, q) = walk(&turns, |_| true);
        let found = detect_turns(&t, &g, &q, &TurnParams::default()).unwrap();
        check_found(&found, 2.0);
        assert!(found[0].angle_deg > 0.0 && found[1].angle_deg < 0.0);
        let per = turns_per_bout(&found, &[0.0, 20.0, 50.0], &[20.0, 50.0, 60.0]).unwrap();
        assert_eq!(
            per.iter().map(|b| b.n_turns).collect::<Vec<_>>(),
            vec![1, 2, 0]
        );
        assert!(
            (per[1].angle_mean_deg - (found[1].angle_deg.abs() + found[2].angle_deg.abs()) / 2.0)
                .abs()
                < 1e-9
        );
        assert!(per[2].duration_mean_s.is_nan());
    }

    #[test]
    fn irregular_thesis_timing_gives_the_same_turns() {
        let (t, g, q) = walk(&TURNS, |i| i % 3 == 0 || i % 7 == 0);
        check_found(
            &detect_turns(&t, &g, &q, &TurnParams::default()).unwrap(),
            3.0,
        );
    }

    #[test]
    fn standing_still_has_no_turns_and_bad_input_is_named() {
        let t: Vec<f64> = (0..1000).map(|i| i as f64 / 100.0).collect();
        let g = vec![[0.0; 3]; t.len()];
        let q = vec![[1.0, 0.0, 0.0, 0.0]; t.len()];
        assert!(detect_turns(&t, &g, &q, &TurnParams::default())
            .unwrap()
            .is_empty());
        let gd = vec![[0.0, 0.0, 90.0]; t.len()];
        assert!(detect_turns(&t, &gd, &q, &TurnParams::default()).is_err());
        let e = detect_turns(&t, &g, &q[..10], &TurnParams::default()).unwrap_err();
        assert!(e.message.contains("quat"), "{}", e.message);
        let p = TurnParams {
            bound_rate_deg_s: 20.0,
            ..TurnParams::default()
        };
        assert!(detect_turns(&t, &g, &q, &p).is_err());
        assert!(turns_per_bout(&[], &[0.0], &[]).is_err());
        let p = TurnParams {
            cutoff_hz: f64::NAN,
            ..TurnParams::default()
        };
        let e = detect_turns(&t, &g, &q, &p).unwrap_err();
        assert!(e.message.contains("TurnParams.cutoff_hz"), "{}", e.message);
    }

    #[test]
    fn turns_per_bout_rejects_nan_and_reversed_times() {
        let turn = |s: f64, e: f64, a: f64| Turn {
            start_s: s,
            end_s: e,
            duration_s: e - s,
            angle_deg: a,
            peak_rate_deg_s: f64::NAN,
        };
        let ok = turns_per_bout(&[turn(1.0, 3.0, -90.0)], &[0.0], &[10.0]).unwrap();
        assert_eq!(ok[0].n_turns, 1);
        assert_eq!(ok[0].angle_mean_deg, 90.0);
        let e = turns_per_bout(
            &[turn(1.0, 3.0, 90.0), turn(f64::NAN, 5.0, 90.0)],
            &[0.0],
            &[10.0],
        )
        .unwrap_err();
        assert!(
            e.message.contains("turn 1") && e.message.contains("finite"),
            "{}",
            e.message
        );
        let e = turns_per_bout(&[turn(1.0, 3.0, f64::NAN)], &[0.0], &[10.0]).unwrap_err();
        assert!(e.message.contains("angle_deg"), "{}", e.message);
        let e = turns_per_bout(&[turn(4.0, 3.0, 90.0)], &[0.0], &[10.0]).unwrap_err();
        assert!(e.message.contains("turn 0 ends"), "{}", e.message);
        let e = turns_per_bout(&[], &[0.0, 20.0], &[10.0, f64::NAN]).unwrap_err();
        assert!(e.message.contains("bout 1"), "{}", e.message);
        let e = turns_per_bout(&[], &[0.0, 20.0], &[10.0, 15.0]).unwrap_err();
        assert!(e.message.contains("bout 1 ends"), "{}", e.message);
    }
}
