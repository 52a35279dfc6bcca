//! Posture per epoch from the "down" vector (thesis Fig. 6-3) and motion: the epoch's mean
//! specific force is gravity in the sensor frame; its angle from the wearer's upright direction
//! says lying (trunk near horizontal), sitting (pelvis and lower back tilted back on a chair) or
//! upright; upright with a large spread of |acc| is upright-moving. Epochs sit on an absolute
//! grid (`floor(t / epoch_s)`), so chunks cut on epoch boundaries give the same result as one run.

use serde::{Deserialize, Serialize};

use crate::error::{check, Error, Result};
use crate::quat;

pub const LYING: u8 = 0;
pub const SITTING: u8 = 1;
pub const STANDING: u8 = 2;
pub const UPRIGHT_MOVING: u8 = 3;
pub const TRANSITION: u8 = 4;
pub const NAMES: [&str; 5] = ["lying", "sitting", "standing", "upright_moving", "transition"];

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PostureParams {
    pub epoch_s: f64,
    /// The sensor-frame direction that points up when the wearer stands (from the profile or
    /// estimated from walking).
    pub upright_axis: [f64; 3],
    /// Inclination from upright at or above which the trunk is lying.
    pub lying_deg: f64,
    /// Inclination at or above which (below lying) the wearer sits.
    pub sitting_deg: f64,
    /// Standard deviation of |acc| within the epoch above which an upright wearer is moving.
    pub moving_acc_std_m_s2: f64,
    /// A posture held for less than this between two others is a transition.
    pub min_posture_s: f64,
}

impl Default for PostureParams {
    fn default() -> Self {
        PostureParams {
            epoch_s: 1.0,
            upright_axis: [0.0, 0.0, 1.0],
            lying_deg: 60.0,
            sitting_deg: 12.0,
            moving_acc_std_m_s2: 0.8,
            min_posture_s: 3.0,
        }
    }
}

impl PostureParams {
    fn validate(&self) -> Result<()> {
        if !(self.epoch_s > 0.0 && self.epoch_s.is_finite()) {
            return Err(Error::value(format!("PostureParams.epoch_s must be positive; got {}", self.epoch_s)));
        }
        if quat::vnorm(&self.upright_axis) < 1e-6 || !self.upright_axis.iter().all(|v| v.is_finite()) {
            return Err(Error::value("PostureParams.upright_axis must be a non-zero vector"));
        }
        if !(0.0 < self.sitting_deg && self.sitting_deg < self.lying_deg && self.lying_deg <= 90.0) {
            return Err(Error::value(format!(
                "PostureParams needs 0 < sitting_deg ({}) < lying_deg ({}) ≤ 90",
                self.sitting_deg, self.lying_deg
            )));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PostureEpochs {
    /// Absolute epoch index (start = index · epoch_s); epochs without samples are absent.
    pub index: Vec<i64>,
    pub posture: Vec<u8>,
    pub inclination_deg: Vec<f64>,
    pub acc_std_m_s2: Vec<f64>,
    pub n_samples: Vec<u32>,
}

/// Posture of each epoch that has samples (before transition smoothing).
pub fn classify_posture(time_s: &[f64], acc_m_s2: &[[f64; 3]], params: &PostureParams) -> Result<PostureEpochs> {
    params.validate()?;
    check::same_len("time_s", time_s.len(), "acc_m_s2", acc_m_s2.len())?;
    check::increasing_time(time_s)?;
    check::finite3("acc_m_s2", acc_m_s2)?;
    let up = quat::vscale(&params.upright_axis, 1.0 / quat::vnorm(&params.upright_axis));
    let mut out = PostureEpochs::default();
    let mut i = 0;
    while i < time_s.len() {
        let k = (time_s[i] / params.epoch_s).floor() as i64;
        let mut j = i;
        let (mut sum, mut s1, mut s2) = ([0.0; 3], 0.0, 0.0);
        while j < time_s.len() && (time_s[j] / params.epoch_s).floor() as i64 == k {
            let a = &acc_m_s2[j];
            for c in 0..3 {
                sum[c] += a[c];
            }
            let m = quat::vnorm(a);
            s1 += m;
            s2 += m * m;
            j += 1;
        }
        let n = (j - i) as f64;
        let mean = quat::vscale(&sum, 1.0 / n);
        let g = quat::vnorm(&mean);
        let incl = if g > 0.0 { (quat::dot(&mean, &up) / g).clamp(-1.0, 1.0).acos().to_degrees() } else { 90.0 };
        let var = if n > 1.0 { ((s2 - s1 * s1 / n) / (n - 1.0)).max(0.0) } else { 0.0 };
        let std = var.sqrt();
        let p = if incl >= params.lying_deg {
            LYING
        } else if incl >= params.sitting_deg {
            SITTING
        } else if std >= params.moving_acc_std_m_s2 {
            UPRIGHT_MOVING
        } else {
            STANDING
        };
        out.index.push(k);
        out.posture.push(p);
        out.inclination_deg.push(incl);
        out.acc_std_m_s2.push(std);
        out.n_samples.push((j - i) as u32);
        i = j;
    }
    Ok(out)
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// Start of the transition (end of the previous stable posture), s.
    pub start_s: f64,
    /// Start of the new stable posture, s.
    pub end_s: f64,
    pub from: u8,
    pub to: u8,
}

/// Runs of one posture shorter than `min_posture_s` between two stable postures become
/// TRANSITION; upright-moving and standing are one "upright" posture for that purpose (walking
/// stops and starts are not postural transitions). Returns the smoothed postures and the
/// transitions between stable postures (lying, sitting, upright).
pub fn postural_transitions(index: &[i64], posture: &[u8], params: &PostureParams) -> Result<(Vec<u8>, Vec<Transition>)> {
    check::same_len("index", index.len(), "posture", posture.len())?;
    if let Some(i) = posture.iter().position(|&p| p > TRANSITION) {
        return Err(Error::value(format!("posture {i} is {}; known codes are 0..=4", posture[i])));
    }
    let group = |p: u8| if p == UPRIGHT_MOVING { STANDING } else { p };
    // Runs of the same group over consecutive epochs.
    let mut runs: Vec<(usize, usize, u8)> = Vec::new();
    for (i, &p) in posture.iter().enumerate() {
        let g = group(p);
        match runs.last_mut() {
            Some(r) if r.2 == g && index[i] == index[r.1] + 1 => r.1 = i,
            _ => runs.push((i, i, g)),
        }
    }
    let min_epochs = (params.min_posture_s / params.epoch_s).ceil() as i64;
    let stable: Vec<bool> = runs.iter().map(|r| index[r.1] - index[r.0] + 1 >= min_epochs && r.2 != TRANSITION).collect();
    let mut smoothed = posture.to_vec();
    let mut transitions = Vec::new();
    let mut last_stable: Option<usize> = None;
    for (ri, r) in runs.iter().enumerate() {
        if !stable[ri] {
            for p in &mut smoothed[r.0..=r.1] {
                *p = TRANSITION;
            }
            continue;
        }
        if let Some(ls) = last_stable {
            let prev = runs[ls];
            let contiguous = (prev.1 + 1..r.0).all(|k| index[k] == index[k - 1] + 1) && index[r.0] == index[r.0 - 1] + 1;
            if prev.2 != r.2 && contiguous {
                transitions.push(Transition {
                    start_s: (index[prev.1] + 1) as f64 * params.epoch_s,
                    end_s: index[r.0] as f64 * params.epoch_s,
                    from: prev.2,
                    to: r.2,
                });
            }
        }
        last_stable = Some(ri);
    }
    Ok((smoothed, transitions))
}

#[cfg(test)]
mod tests {
    use super::*;
    const G: f64 = 9.80665;

    fn tilt(deg: f64) -> [f64; 3] {
        let r = deg.to_radians();
        [G * r.sin(), 0.0, G * r.cos()]
    }

    #[test]
    fn classes_from_inclination_and_motion() {
        let fs = 50.0;
        let mut t = Vec::new();
        let mut a = Vec::new();
        let plan = [(2.0, false, STANDING), (25.0, false, SITTING), (85.0, false, LYING), (3.0, true, UPRIGHT_MOVING)];
        for (seg, (deg, moving, _)) in plan.iter().enumerate() {
            for i in 0..(10.0 * fs) as usize {
                let x = seg as f64 * 10.0 + i as f64 / fs;
                let mut v = tilt(*deg);
                if *moving {
                    v[2] += 2.0 * (2.0 * std::f64::consts::PI * 2.0 * x).sin();
                }
                t.push(x);
                a.push(v);
            }
        }
        let e = classify_posture(&t, &a, &PostureParams::default()).unwrap();
        assert_eq!(e.index.len(), 40);
        for (k, &p) in e.posture.iter().enumerate() {
            assert_eq!(p, plan[k / 10].2, "epoch {k}");
        }
        assert!((e.inclination_deg[15] - 25.0).abs() < 1e-9);
    }

    #[test]
    fn transitions_between_stable_postures_only() {
        // sit 10 s, 2 s of standing-up (leaning forward reads as sitting for one epoch),
        // stand 10 s with a walk, 1 s blip of sitting, stand.
        let mut p = vec![SITTING; 10];
        p.extend([TRANSITION, LYING]);
        p.extend([STANDING; 5]);
        p.extend([UPRIGHT_MOVING; 5]);
        p.push(SITTING);
        p.extend([STANDING; 6]);
        let idx: Vec<i64> = (0..p.len() as i64).collect();
        let (s, tr) = postural_transitions(&idx, &p, &PostureParams::default()).unwrap();
        assert_eq!(tr.len(), 1);
        assert_eq!((tr[0].from, tr[0].to), (SITTING, STANDING));
        assert_eq!((tr[0].start_s, tr[0].end_s), (10.0, 12.0));
        assert_eq!(s[10], TRANSITION);
        assert_eq!(s[11], TRANSITION); // one epoch of anything is too short to be stable
        assert_eq!(s[22], TRANSITION);
    }

    #[test]
    fn a_gap_is_not_a_transition() {
        let p = [SITTING, SITTING, SITTING, STANDING, STANDING, STANDING];
        let idx = [0, 1, 2, 100, 101, 102];
        let (_, tr) = postural_transitions(&idx, &p, &PostureParams::default()).unwrap();
        assert!(tr.is_empty());
    }

    #[test]
    fn chunks_on_epoch_boundaries_equal_one_run() {
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.013).collect();
        let a: Vec<[f64; 3]> = t.iter().map(|x| tilt(40.0 * (x * 0.3).sin().abs())).collect();
        let p = PostureParams::default();
        let whole = classify_posture(&t, &a, &p).unwrap();
        let cut = t.iter().position(|&x| x >= 5.0).unwrap();
        let mut a1 = classify_posture(&t[..cut], &a[..cut], &p).unwrap();
        let a2 = classify_posture(&t[cut..], &a[cut..], &p).unwrap();
        a1.index.extend(a2.index);
        a1.posture.extend(a2.posture);
        assert_eq!(a1.index, whole.index);
        assert_eq!(a1.posture, whole.posture);
    }

    #[test]
    fn bad_input() {
        assert!(classify_posture(&[0.0, 0.0], &[[0.0, 0.0, G]; 2], &PostureParams::default()).is_err());
        let p = PostureParams { sitting_deg: 70.0, ..PostureParams::default() };
        assert!(classify_posture(&[0.0], &[[0.0, 0.0, G]], &p).is_err());
        assert!(postural_transitions(&[0], &[9], &PostureParams::default()).is_err());
    }
}
