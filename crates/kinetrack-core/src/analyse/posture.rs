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
pub const NAMES: [&str; 5] = [
    "lying",
    "sitting",
    "standing",
    "upright_moving",
    "transition",
];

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
            return Err(Error::value(format!(
                "PostureParams.epoch_s must be positive; got {}",
                self.epoch_s
            )));
        }
        if quat::vnorm(&self.upright_axis) < 1e-6
            || !self.upright_axis.iter().all(|v| v.is_finite())
        {
            return Err(Error::value(
                "PostureParams.upright_axis must be a non-zero vector",
            ));
        }
        if !(0.0 < self.sitting_deg && self.sitting_deg < self.lying_deg && self.lying_deg <= 90.0)
        {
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
pub fn classify_posture(
    time_s: &[f64],
    acc_m_s2: &[[f64; 3]],
    params: &PostureParams,
) -> Result<PostureEpochs> {
    params.validate()?;
    check::same_len("time_s", time_s.len(), "acc_m_s2", acc_m_s2.len())?;
    check::increasing_time(time_s)?;
    check::finite3("acc_m_s2", acc_m_s2)?;
    let up = quat::vscale(
        &params.upright_axis,
        1.0 / quat::vnorm(&params.upright_axis),
    );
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
        let incl = if g > 0.0 {
            (quat::dot(&mean, &up) / g)
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees()
        } else {
            90.0
        };
        let var = if n > 1.0 {
            ((s2 - s1 * s1 / n) / (n - 1.0)).max(0.0)
        } else {
            0.0
        };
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
pub fn postural_transitions(
    index: &[i64],
    posture: &[u8],
    params: &PostureParams,
) -> Result<(Vec<u8>, Vec<Transition>)> {
    check::same_len("index", index.len(), "posture", posture.len())?;
    if let Some(i) = posture.iter().position(|&p| p > TRANSITION) {
        return Err(Error::value(format!(
            "posture {i} is {}; known codes are 0..=4",
            posture[i]
        )));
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
    let stable: Vec<bool> = runs
        .iter()
        .map(|r| index[r.1] - index[r.0] + 1 >= min_epochs && r.2 != TRANSITION)
        .collect();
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
            let contiguous = (prev.1 + 1..r.0).all(|k| index[k] == index[k - 1] + 1)
                && index[r.0] == index[r.0 - 1] + 1;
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RefineParams {
    /// How far before the coarse start and after the coarse end the movement may lie, s
    /// (at most `guard_s`: the levels' windows lie beyond).
    pub search_s: f64,
    /// Length of the windows the postures' own inclination levels are taken from (their
    /// medians), beginning `guard_s` away from the coarse start / end, s.
    pub level_s: f64,
    pub guard_s: f64,
    /// Within this many degrees of its level the trunk is still (or already) in a posture.
    pub band_deg: f64,
}

impl Default for RefineParams {
    fn default() -> Self {
        // Leaning forward to stand up reads as sitting for an epoch or two: the levels are
        // taken, and the movement searched for, 2 s beyond the coarse bounds.
        RefineParams {
            search_s: 2.0,
            level_s: 2.0,
            guard_s: 2.0,
            band_deg: 2.0,
        }
    }
}

impl RefineParams {
    fn validate(&self) -> Result<()> {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !(ok(self.search_s)
            && ok(self.guard_s)
            && self.search_s <= self.guard_s
            && self.level_s > 0.0
            && self.level_s.is_finite()
            && self.band_deg > 0.0
            && self.band_deg.is_finite())
        {
            return Err(Error::value(format!("RefineParams need search_s, guard_s ≥ 0, level_s, band_deg > 0 and search_s ≤ guard_s; got {self:?}")));
        }
        Ok(())
    }
}

fn median_in(start_s: &[f64], incl: &[f64], lo: f64, hi: f64) -> Option<f64> {
    let a = start_s.partition_point(|&t| t < lo);
    let b = start_s.partition_point(|&t| t < hi);
    if a >= b {
        return None;
    }
    Some(super::features::median(&mut incl[a..b].to_vec()))
}

/// Transitions found on coarse epochs, timed on a fine inclination series (`classify_posture`
/// with a short epoch, e.g. 0.2 s: `fine_start_s` the fine epochs' starts, `fine_epoch_s` their
/// length). Each posture's level is the median inclination over `level_s` ending `guard_s`
/// before the coarse start (old) / beginning `guard_s` after the coarse end (new). The movement
/// starts at the first fine epoch more than `band_deg` from the old level (searching from
/// `search_s` before the coarse start) and ends at the fine epoch
/// from which the inclination stays within `band_deg` of the new level. The inclination need
/// not be monotonic (standing up, the trunk first flexes forward). Where a level or a crossing
/// cannot be found (a gap, a posture too short), the coarse bounds stay.
pub fn refine_transitions(
    fine_start_s: &[f64],
    fine_incl_deg: &[f64],
    fine_epoch_s: f64,
    transitions: &[Transition],
    params: &RefineParams,
) -> Result<Vec<Transition>> {
    params.validate()?;
    check::same_len(
        "fine_start_s",
        fine_start_s.len(),
        "fine_incl_deg",
        fine_incl_deg.len(),
    )?;
    check::increasing_time(fine_start_s)?;
    if !(fine_epoch_s > 0.0 && fine_epoch_s.is_finite()) {
        return Err(Error::value(format!(
            "fine_epoch_s must be positive; got {fine_epoch_s}"
        )));
    }
    for (i, tr) in transitions.iter().enumerate() {
        if tr.from > STANDING || tr.to > STANDING {
            return Err(Error::value(format!(
                "transition {i} is {} → {}; a transition joins stable postures 0 lying, 1 sitting, 2 standing",
                tr.from, tr.to
            )));
        }
        if !(tr.start_s.is_finite() && tr.end_s.is_finite() && tr.end_s >= tr.start_s) {
            return Err(Error::time(format!(
                "transition {i} runs from {} s to {} s",
                tr.start_s, tr.end_s
            )));
        }
    }
    let (t, x, p) = (fine_start_s, fine_incl_deg, params);
    let mut out = Vec::with_capacity(transitions.len());
    for tr in transitions {
        let mut r = tr.clone();
        let before = median_in(
            t,
            x,
            tr.start_s - p.guard_s - p.level_s,
            tr.start_s - p.guard_s,
        );
        let after = median_in(t, x, tr.end_s + p.guard_s, tr.end_s + p.guard_s + p.level_s);
        if let (Some(lb), Some(la)) = (before, after) {
            // The movement starts at the first fine epoch out of the old posture's band after
            // its level window, and ends where the trunk last entered the new posture's band
            // before that one's level window (so passing through either level on the way, as
            // the trunk does flexing forward, does not end it early).
            let a = t.partition_point(|&v| v < tr.start_s - p.search_s);
            let b = t.partition_point(|&v| v < tr.end_s + p.search_s);
            let i0 = (a..b).find(|&i| (x[i] - lb).abs() > p.band_deg);
            let i1 = (a..b)
                .rev()
                .find(|&i| (x[i] - la).abs() > p.band_deg)
                .map(|i| i + 1);
            if let (Some(i0), Some(i1)) = (i0, i1) {
                let contiguous =
                    (i0.max(1)..i1.min(t.len())).all(|i| t[i] - t[i - 1] <= 1.5 * fine_epoch_s);
                if i1 > i0 && i1 < t.len() && contiguous {
                    r.start_s = t[i0];
                    r.end_s = t[i1];
                }
            }
        }
        out.push(r);
    }
    Ok(out)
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
        let plan = [
            (2.0, false, STANDING),
            (25.0, false, SITTING),
            (85.0, false, LYING),
            (3.0, true, UPRIGHT_MOVING),
        ];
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
        let a: Vec<[f64; 3]> = t
            .iter()
            .map(|x| tilt(40.0 * (x * 0.3).sin().abs()))
            .collect();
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
    fn refined_transition_times_a_stand_up_to_the_fine_epoch() {
        // Sit at 20°, stand up over [10.3, 12.6] s flexing forward to 35° on the way, stand at 2°.
        let fs = 50.0;
        let incl = |x: f64| {
            if x < 10.3 {
                20.0
            } else if x < 11.3 {
                20.0 + 15.0 * (x - 10.3)
            } else if x < 12.6 {
                35.0 - 33.0 * (x - 11.3) / 1.3
            } else {
                2.0
            }
        };
        let t: Vec<f64> = (0..(25.0 * fs) as usize).map(|i| i as f64 / fs).collect();
        let a: Vec<[f64; 3]> = t.iter().map(|&x| tilt(incl(x))).collect();
        let p = PostureParams::default();
        let coarse = classify_posture(&t, &a, &p).unwrap();
        let (_, tr) = postural_transitions(&coarse.index, &coarse.posture, &p).unwrap();
        assert_eq!(tr.len(), 1);
        let fine = classify_posture(
            &t,
            &a,
            &PostureParams {
                epoch_s: 0.1,
                ..p.clone()
            },
        )
        .unwrap();
        let start: Vec<f64> = fine.index.iter().map(|&k| k as f64 * 0.1).collect();
        let r = refine_transitions(
            &start,
            &fine.inclination_deg,
            0.1,
            &tr,
            &RefineParams::default(),
        )
        .unwrap();
        assert!((r[0].start_s - 10.3).abs() <= 0.2 + 1e-9, "{r:?}");
        assert!((r[0].end_s - 12.6).abs() <= 0.2 + 1e-9, "{r:?}");
        assert!(
            ((r[0].end_s - r[0].start_s) - 2.3).abs() < ((tr[0].end_s - tr[0].start_s) - 2.3).abs()
        );
        assert!(refine_transitions(
            &start,
            &fine.inclination_deg[1..],
            0.1,
            &tr,
            &RefineParams::default()
        )
        .is_err());
        assert!(refine_transitions(
            &start,
            &fine.inclination_deg,
            0.1,
            &tr,
            &RefineParams {
                band_deg: 0.0,
                ..RefineParams::default()
            }
        )
        .is_err());
        let bad = vec![Transition {
            to: TRANSITION,
            ..tr[0].clone()
        }];
        let e = refine_transitions(
            &start,
            &fine.inclination_deg,
            0.1,
            &bad,
            &RefineParams::default(),
        )
        .unwrap_err();
        assert!(e.message.contains("transition 0 is"), "{}", e.message);
        let bad = vec![Transition {
            end_s: f64::NAN,
            ..tr[0].clone()
        }];
        assert!(refine_transitions(
            &start,
            &fine.inclination_deg,
            0.1,
            &bad,
            &RefineParams::default()
        )
        .is_err());
    }

    #[test]
    fn bad_input() {
        assert!(
            classify_posture(&[0.0, 0.0], &[[0.0, 0.0, G]; 2], &PostureParams::default()).is_err()
        );
        let p = PostureParams {
            sitting_deg: 70.0,
            ..PostureParams::default()
        };
        assert!(classify_posture(&[0.0], &[[0.0, 0.0, G]], &p).is_err());
        assert!(postural_transitions(&[0], &[9], &PostureParams::default()).is_err());
    }
}
