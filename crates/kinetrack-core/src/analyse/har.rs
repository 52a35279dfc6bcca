//! Activity recognition (the six HAPT activities and the six postural transitions) from a
//! waist-worn sensor: window features (`har_windows.rs`, `har_upright.rs`), a tree ensemble
//! (`model.rs`) scoring each window, and the decoding of the window probabilities into one
//! label per sample (`decode`: neighbour averaging, then the most probable sequence under the
//! postural-transition physics and bout durations, `har_sequence.rs`). Batch (non-causal: the
//! "after" context and the sequence decoder see the whole recording).

use serde::{Deserialize, Serialize};

use super::har_sequence::{DurationModel, Durations};
use super::model::TreeEnsemble;
use crate::error::{Error, Result};

pub use super::har_windows::{windows, Windows, FEATURE_NAMES, N_FEATURES};

/// HAPT's labels: 1 walking, 2 upstairs, 3 downstairs, 4 sitting, 5 standing, 6 lying,
/// 7 stand→sit, 8 sit→stand, 9 sit→lie, 10 lie→sit, 11 stand→lie, 12 lie→stand.
pub const ACTIVITY_NAMES: [&str; 12] = [
    "walking",
    "walking_upstairs",
    "walking_downstairs",
    "sitting",
    "standing",
    "lying",
    "stand_to_sit",
    "sit_to_stand",
    "sit_to_lie",
    "lie_to_sit",
    "stand_to_lie",
    "lie_to_stand",
];

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Windows whose |a| std lies in this band (walking-like) define the recording's upright
    /// sensor direction; posture is then also judged relative to it, which removes how each
    /// person happens to wear the sensor.
    pub walking_std_min_m_s2: f64,
    pub walking_std_max_m_s2: f64,
    /// ... and whose posture before and after differ by less than this (a walking bout holds
    /// the trunk's direction; a window next to a posture change does not).
    pub walking_steady_max_rad: f64,
    pub window_s: f64,
    pub step_s: f64,
    /// Length of the before/after posture context.
    pub context_s: f64,
    /// Length of the long intensity window centred on the window.
    pub long_window_s: f64,
    /// Length of the posture average centred on the window (a static posture lasts longer
    /// than a window; its tilt is estimated better over a longer span).
    pub long_context_s: f64,
    /// Consecutive windows with |a| std below this are one still run; each takes the run's mean
    /// gravity direction (sitting and standing differ by a few degrees of pelvis tilt).
    pub still_std_max_m_s2: f64,
    /// Still runs at least this long are the postures the window is compared with (its tilt
    /// minus the previous and the next one's: sitting down tilts the pelvis back from standing,
    /// standing up the reverse, whoever wears it).
    pub still_run_min_windows: usize,
    /// Half-window length for the vertical-force difference (sitting down: less than g first,
    /// then more; standing up: the reverse).
    pub half_s: f64,
    /// Window probabilities are averaged over this many neighbours on each side (neighbouring
    /// windows overlap by 92 %: averaging removes the forest's window-to-window noise). The
    /// reported probabilities and the emissions of the sequence decoder.
    pub smooth_windows: usize,
    /// Labels from the most probable sequence under the postural-transition physics
    /// (`har_sequence.rs`) instead of the per-window argmax.
    pub viterbi: bool,
    /// Mean length of an activity or posture bout (walking, stairs, sitting, standing,
    /// lying), s: the decoder's chance of leaving one per window is `step_s` over this.
    pub activity_mean_s: f64,
    /// Shortest and mean length of a postural transition, s: the decoder holds a transition
    /// for at least `transition_min_s` (a chain of windows) and on average `transition_mean_s`
    /// (sitting down or getting up takes 1.5–5 s; a one-window "transition" is not one).
    pub transition_min_s: f64,
    pub transition_mean_s: f64,
    /// Window probabilities are floored here before the logarithm (one confident wrong window
    /// cannot veto a sequence).
    pub emission_floor: f64,
    pub max_dt_s: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            walking_std_min_m_s2: 0.06 * crate::GRAVITY_M_S2,
            walking_std_max_m_s2: 0.6 * crate::GRAVITY_M_S2,
            walking_steady_max_rad: 0.1,
            window_s: 4.0,
            step_s: 0.32,
            context_s: 2.0,
            long_window_s: 6.0,
            long_context_s: 30.0,
            still_std_max_m_s2: 0.03 * crate::GRAVITY_M_S2,
            still_run_min_windows: 10,
            half_s: 1.5,
            smooth_windows: 2,
            viterbi: true,
            activity_mean_s: 10.0,
            transition_min_s: 1.92,
            transition_mean_s: 5.0,
            emission_floor: 0.01,
            max_dt_s: 0.1,
        }
    }
}

impl Params {
    pub fn validate(&self) -> Result<()> {
        check_positive(&[
            ("window_s", self.window_s),
            ("step_s", self.step_s),
            ("context_s", self.context_s),
            ("long_window_s", self.long_window_s),
            ("max_dt_s", self.max_dt_s),
            ("long_context_s", self.long_context_s),
            ("still_std_max_m_s2", self.still_std_max_m_s2),
            ("half_s", self.half_s),
            ("walking_steady_max_rad", self.walking_steady_max_rad),
        ])?;
        if !(self.emission_floor > 0.0 && self.emission_floor < 1.0) {
            return Err(Error::value(format!(
                "activity parameter emission_floor must be in (0, 1); got {}",
                self.emission_floor
            )));
        }
        self.durations().validate(self.step_s)
    }

    pub fn durations(&self) -> Durations {
        Durations {
            activity_mean_s: self.activity_mean_s,
            transition_min_s: self.transition_min_s,
            transition_mean_s: self.transition_mean_s,
        }
    }
}

/// Each named activity parameter must be finite and positive (the error names the first that
/// is not).
pub(super) fn check_positive(params: &[(&str, f64)]) -> Result<()> {
    for &(n, v) in params {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::value(format!(
                "activity parameter {n} must be positive; got {v}"
            )));
        }
    }
    Ok(())
}

#[derive(Debug)]
pub struct Classified {
    /// HAPT label per sample (1..12).
    pub label: Vec<i64>,
    pub centre_s: Vec<f64>,
    /// Smoothed class probabilities per window, columns in `classes` order.
    pub probability: Vec<Vec<f64>>,
    pub classes: Vec<i64>,
}

pub fn check_model(model: &TreeEnsemble) -> Result<()> {
    if model.n_features() != N_FEATURES
        || model
            .feature_names
            .iter()
            .zip(FEATURE_NAMES)
            .any(|(a, b)| a != b)
    {
        return Err(Error::format(format!(
            "model features {:?} are not the activity recogniser's {:?}",
            model.feature_names, FEATURE_NAMES
        )));
    }
    Ok(())
}

/// Labels per sample from the raw sensor data: windows, the model's window probabilities, then
/// `decode`.
pub fn classify(
    time_s: &[f64],
    acc: &[[f64; 3]],
    gyr: &[[f64; 3]],
    model: &TreeEnsemble,
    p: &Params,
) -> Result<Classified> {
    check_model(model)?;
    let w = windows(time_s, acc, gyr, p)?;
    let raw: Vec<Vec<f64>> = w
        .features
        .iter()
        .map(|f| model.predict_proba(f))
        .collect::<Result<_>>()?;
    decode(time_s, w.centre_s, &raw, &model.classes, p)
}

/// Labels per sample from window probabilities (`raw`, one row per window centre, columns in
/// `classes` order): each window's probabilities are averaged with `smooth_windows` neighbours
/// on each side, the window labels are the most probable sequence under the transition physics
/// and bout durations (`viterbi`; else the argmax of the averages), and each sample takes its
/// nearest window's label. Separate from `classify` so that one set of window probabilities
/// can be decoded under several settings (the benchmark's cross-validation).
pub fn decode(
    time_s: &[f64],
    centre_s: Vec<f64>,
    raw: &[Vec<f64>],
    classes: &[i64],
    p: &Params,
) -> Result<Classified> {
    p.validate()?;
    if centre_s.len() != raw.len() {
        return Err(Error::shape(format!(
            "{} window centres for {} probability rows",
            centre_s.len(),
            raw.len()
        )));
    }
    if centre_s.windows(2).any(|c| !(c[1] > c[0])) {
        return Err(Error::value("window centres must increase"));
    }
    let nc = classes.len();
    if let Some(t) = raw.iter().position(|r| r.len() != nc) {
        return Err(Error::shape(format!(
            "window {t} has {} probabilities for {nc} classes",
            raw[t].len()
        )));
    }
    let mut prob = vec![vec![0.0; nc]; raw.len()];
    for i in 0..raw.len() {
        let lo = i.saturating_sub(p.smooth_windows);
        let hi = (i + p.smooth_windows + 1).min(raw.len());
        for j in lo..hi {
            for c in 0..nc {
                prob[i][c] += raw[j][c] / (hi - lo) as f64;
            }
        }
    }
    let win_label: Vec<i64> = if p.viterbi {
        let m = DurationModel::new(classes, p.step_s, &p.durations())?;
        m.decode(&prob, p.emission_floor)?
            .into_iter()
            .map(|i| classes[i])
            .collect()
    } else {
        prob.iter()
            .map(|q| classes[TreeEnsemble::argmax(q)])
            .collect()
    };
    let mut label = Vec::with_capacity(time_s.len());
    let mut k = 0usize;
    for &t in time_s {
        if win_label.is_empty() {
            break;
        }
        while k + 1 < centre_s.len() && (centre_s[k + 1] - t).abs() <= (centre_s[k] - t).abs() {
            k += 1;
        }
        label.push(win_label[k]);
    }
    Ok(Classified {
        label,
        centre_s,
        probability: prob,
        classes: classes.to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decode_checks_its_input_and_labels_each_sample_by_its_nearest_window() {
        let classes = [4, 5];
        let p = Params {
            viterbi: false,
            smooth_windows: 0,
            ..Params::default()
        };
        let raw = vec![vec![0.9, 0.1], vec![0.2, 0.8]];
        let d = decode(&[0.0, 0.4, 0.6, 2.0], vec![0.0, 1.0], &raw, &classes, &p).unwrap();
        assert_eq!(d.label, vec![4, 4, 5, 5]);
        assert!(decode(&[0.0], vec![0.0], &raw, &classes, &p).is_err());
        assert!(decode(&[0.0], vec![1.0, 0.0], &raw, &classes, &p).is_err());
        let bad = Params {
            transition_mean_s: 0.1,
            ..Params::default()
        };
        let e = decode(&[0.0], vec![0.0, 1.0], &raw, &classes, &bad).unwrap_err();
        assert!(e.message.contains("transition_mean_s"), "{}", e.message);
    }
}
