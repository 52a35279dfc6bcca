//! Rest (stillness) detection shared by filters and calibration.
//!
//! The thesis rest test (Nelson 2005, §4.1 and `process_data.m`): the device is at rest when the
//! smoothed acceleration has the magnitude of gravity *and* the signal has been stable for longer
//! than a hold period. The caller decides what "stable" measures (the thesis: change of the raw
//! vector between packets; kinetrack's fixed variant: deviation from the smoothed vector plus a
//! gyro bound), so one detector serves both the faithful and the corrected filter.

use serde::{Deserialize, Serialize};

/// Thresholds of the rest test. Magnitudes are in units of the reference norm (g for the
/// thesis), so a single set works whatever unit the caller measures in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RestParams {
    /// Smoothed |a| must lie strictly between these (thesis: 0.98 and 1.01 g).
    pub norm_min: f64,
    pub norm_max: f64,
    /// A sample is still when its stability measure is strictly below this (thesis: 0.01 g).
    pub still_max: f64,
    /// …and its gyro magnitude is strictly below this, rad/s (the thesis has no gyro test: ∞).
    pub gyr_max_rad_s: f64,
    /// Rest needs strictly more than this many consecutive still samples (thesis: τ_rest = 30)…
    pub hold_samples: u64,
    /// …and at least this much still time, s (0 for the thesis, which counts packets only).
    pub hold_s: f64,
}

/// Running state: how long the signal has been still.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RestState {
    pub still_samples: u64,
    pub still_s: f64,
}

/// One step of the rest test. `norm` is the smoothed magnitude (in reference units), `still` the
/// caller's stability measure, `gyr_norm_rad_s` the gyro magnitude, `dt_s` the sample's time step.
#[inline]
pub fn update(
    p: &RestParams,
    s: &mut RestState,
    norm: f64,
    still: f64,
    gyr_norm_rad_s: f64,
    dt_s: f64,
) -> bool {
    if still < p.still_max && gyr_norm_rad_s < p.gyr_max_rad_s {
        s.still_samples += 1;
        s.still_s += dt_s;
    } else {
        s.still_samples = 0;
        s.still_s = 0.0;
    }
    p.norm_min < norm
        && norm < p.norm_max
        && s.still_samples > p.hold_samples
        && s.still_s >= p.hold_s
}

#[cfg(test)]
mod tests {
    use super::*;

    const THESIS: RestParams = RestParams {
        norm_min: 0.98,
        norm_max: 1.01,
        still_max: 0.01,
        gyr_max_rad_s: f64::INFINITY,
        hold_samples: 30,
        hold_s: 0.0,
    };

    #[test]
    fn rest_needs_more_than_hold_samples_and_gravity_norm() {
        let mut s = RestState::default();
        let flags: Vec<bool> = (0..40)
            .map(|_| update(&THESIS, &mut s, 1.0, 0.0, 0.0, 0.03))
            .collect();
        // The 31st still sample is the first with still_count > 30.
        assert_eq!(flags.iter().position(|&f| f), Some(30));
        assert!(
            !update(&THESIS, &mut s, 1.02, 0.0, 0.0, 0.03),
            "norm outside the window"
        );
        assert!(
            !update(&THESIS, &mut s, 1.0, 0.02, 0.0, 0.03),
            "movement resets the count"
        );
        assert_eq!(s.still_samples, 0);
    }

    #[test]
    fn gyro_and_time_bounds_apply() {
        let p = RestParams {
            gyr_max_rad_s: 0.1,
            hold_samples: 0,
            hold_s: 1.0,
            ..THESIS
        };
        let mut s = RestState::default();
        let n_before = (0..9)
            .filter(|_| update(&p, &mut s, 1.0, 0.0, 0.0, 0.1))
            .count();
        assert_eq!(n_before, 0);
        assert!(update(&p, &mut s, 1.0, 0.0, 0.0, 0.1000001));
        assert!(
            !update(&p, &mut s, 1.0, 0.0, 0.2, 0.1),
            "rotation is not rest"
        );
    }
}
