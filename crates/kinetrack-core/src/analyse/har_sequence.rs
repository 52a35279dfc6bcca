//! Temporal decoding of the activity windows: the most probable label sequence (Viterbi) under
//! a model of how postures change and how long they last. Moves: sitting becomes standing only
//! through a sit-to-stand transition, lying is left only by getting up, walking and the stairs
//! follow standing. Durations, in seconds: a postural transition lasts at least
//! `transition_min_s` (a chain of windows the decoder must pass through) and on average
//! `transition_mean_s`; an activity bout lasts on average `activity_mean_s` (a geometric tail:
//! the chance of leaving per window is the window step over the mean). Window probabilities act
//! as emissions (the forest's posteriors, floored; flat priors: the protocol's class frequencies
//! say nothing about a patient's day).

use crate::error::{Error, Result};

/// HAPT codes a window of class `c` may move to besides staying (1 walking, 2 upstairs,
/// 3 downstairs, 4 sitting, 5 standing, 6 lying, 7 stand→sit, 8 sit→stand, 9 sit→lie,
/// 10 lie→sit, 11 stand→lie, 12 lie→stand). `None` for an unknown code: anything goes.
pub fn allowed_moves(c: i64) -> Option<&'static [i64]> {
    Some(match c {
        1 => &[2, 3, 5],
        2 => &[1, 3, 5],
        3 => &[1, 2, 5],
        4 => &[8, 9],
        5 => &[1, 2, 3, 7, 11],
        6 => &[10, 12],
        7 => &[4],
        8 => &[5],
        9 => &[6],
        10 => &[4],
        11 => &[6],
        12 => &[5],
        _ => return None,
    })
}

/// The postural transitions (HAPT 7–12): the classes with a minimum duration.
pub fn is_transition(c: i64) -> bool {
    (7..=12).contains(&c)
}

/// Probability of a move the physics forbids (not zero: a recording may start or resume
/// mid-transition, and a sensor can be taken off and put on again).
pub const FORBIDDEN_PROBABILITY: f64 = 1e-12;

/// Bout durations of the decoder, s.
#[derive(Debug, Clone, PartialEq)]
pub struct Durations {
    pub activity_mean_s: f64,
    pub transition_min_s: f64,
    pub transition_mean_s: f64,
}

impl Durations {
    /// Windows in the chain of a class (at least one) and the stay probability of its last one,
    /// so that the mean duration is `mean_s`: (n − 1) forced steps + a geometric tail of mean
    /// 1 / (1 − stay) windows.
    fn chain(min_s: f64, mean_s: f64, step_s: f64) -> (usize, f64) {
        let n = ((min_s / step_s).round() as usize).max(1);
        let tail = mean_s / step_s - n as f64 + 1.0;
        (n, 1.0 - 1.0 / tail)
    }

    pub fn validate(&self, step_s: f64) -> Result<()> {
        super::har::check_positive(&[
            ("activity_mean_s", self.activity_mean_s),
            ("transition_min_s", self.transition_min_s),
            ("transition_mean_s", self.transition_mean_s),
        ])?;
        let (_, stay) = Self::chain(step_s, self.activity_mean_s, step_s);
        if !(stay > 0.0 && stay < 1.0) {
            return Err(Error::value(format!(
                "activity parameter activity_mean_s ({} s) must exceed one window step ({step_s} s)",
                self.activity_mean_s
            )));
        }
        let (n, stay) = Self::chain(self.transition_min_s, self.transition_mean_s, step_s);
        if !(stay > 0.0 && stay < 1.0) {
            return Err(Error::value(format!(
                "activity parameter transition_mean_s ({} s) must exceed transition_min_s ({} s, {n} windows) by more than a window step ({step_s} s)",
                self.transition_mean_s, self.transition_min_s
            )));
        }
        Ok(())
    }
}

/// The expanded state space: each class is a chain of states (one for an activity, the
/// minimum duration's worth of windows for a transition), with log transition probabilities.
pub struct DurationModel {
    /// Class index (column of the window probabilities) of each state.
    pub class_of: Vec<usize>,
    /// First state of each class's chain (where moves into the class arrive).
    pub first: Vec<usize>,
    /// Log transition matrix over states (row: from, column: to); each row sums to one.
    pub log_a: Vec<Vec<f64>>,
}

impl DurationModel {
    pub fn new(classes: &[i64], step_s: f64, d: &Durations) -> Result<Self> {
        d.validate(step_s)?;
        let chains: Vec<(usize, f64)> = classes
            .iter()
            .map(|&c| {
                if is_transition(c) {
                    Durations::chain(d.transition_min_s, d.transition_mean_s, step_s)
                } else {
                    Durations::chain(step_s, d.activity_mean_s, step_s)
                }
            })
            .collect();
        let (mut class_of, mut first) = (vec![], vec![]);
        for (ci, &(n, _)) in chains.iter().enumerate() {
            first.push(class_of.len());
            class_of.extend(std::iter::repeat_n(ci, n));
        }
        let s = class_of.len();
        if s > u16::MAX as usize {
            return Err(Error::shape(format!(
                "{s} decoder states: too many classes or too long a minimum duration"
            )));
        }
        let mut log_a = vec![vec![FORBIDDEN_PROBABILITY; s]; s];
        for (ci, &c) in classes.iter().enumerate() {
            let (n, stay) = chains[ci];
            let f = first[ci];
            for k in 0..n - 1 {
                log_a[f + k][f + k + 1] = 1.0;
            }
            let last = f + n - 1;
            log_a[last][last] = stay;
            let to: Vec<usize> = match allowed_moves(c) {
                Some(m) => (0..classes.len())
                    .filter(|&j| m.contains(&classes[j]))
                    .collect(),
                None => (0..classes.len()).filter(|&j| j != ci).collect(),
            };
            for &j in &to {
                log_a[last][first[j]] = (1.0 - stay) / to.len() as f64;
            }
        }
        for row in log_a.iter_mut() {
            let sum: f64 = row.iter().sum();
            row.iter_mut().for_each(|v| *v = (*v / sum).ln());
        }
        Ok(DurationModel {
            class_of,
            first,
            log_a,
        })
    }

    /// Class index of the most probable state sequence, per window.
    pub fn decode(&self, prob: &[Vec<f64>], emission_floor: f64) -> Result<Vec<usize>> {
        let k = self.first.len();
        let path = viterbi(prob, k, &self.class_of, &self.log_a, emission_floor)?;
        Ok(path.into_iter().map(|s| self.class_of[s]).collect())
    }
}

/// Most probable state per window. `prob` rows are window probabilities over `n_classes` (in
/// 0..=1: a NaN would otherwise become the floor unseen); state `s` emits column `emit[s]`.
pub fn viterbi(
    prob: &[Vec<f64>],
    n_classes: usize,
    emit: &[usize],
    log_a: &[Vec<f64>],
    emission_floor: f64,
) -> Result<Vec<usize>> {
    let k = log_a.len();
    if !(emission_floor > 0.0 && emission_floor <= 1.0) {
        return Err(Error::value(format!(
            "emission_floor must be in (0, 1]; got {emission_floor}"
        )));
    }
    if k == 0
        || k > u16::MAX as usize
        || log_a.iter().any(|r| r.len() != k)
        || emit.len() != k
        || emit.iter().any(|&c| c >= n_classes)
    {
        return Err(Error::shape(format!(
            "the transition matrix must be square with 1..=65535 states, each emitting one of {n_classes} classes; got {k} rows"
        )));
    }
    for (t, row) in prob.iter().enumerate() {
        if row.len() != n_classes {
            return Err(Error::shape(format!(
                "window {t} has {} probabilities for {n_classes} classes",
                row.len()
            )));
        }
        // (A rounding error's worth of tolerance: smoothed posteriors are sums of fractions.)
        if let Some(j) = row.iter().position(|p| !(-1e-9..=1.0 + 1e-9).contains(p)) {
            return Err(Error::value(format!(
                "window {t}: probability of class {j} is {}, not in 0..=1",
                row[j]
            )));
        }
    }
    let n = prob.len();
    if n == 0 {
        return Ok(vec![]);
    }
    let log_emit =
        |t: usize| -> Vec<f64> { prob[t].iter().map(|p| p.max(emission_floor).ln()).collect() };
    let e0 = log_emit(0);
    let mut score: Vec<f64> = (0..k).map(|s| e0[emit[s]]).collect();
    let mut back = vec![0u16; n * k];
    let mut next = vec![0.0; k];
    for t in 1..n {
        let e = log_emit(t);
        for j in 0..k {
            let (mut best, mut arg) = (f64::NEG_INFINITY, 0usize);
            for i in 0..k {
                let v = score[i] + log_a[i][j];
                if v > best {
                    best = v;
                    arg = i;
                }
            }
            next[j] = best + e[emit[j]];
            back[t * k + j] = arg as u16;
        }
        std::mem::swap(&mut score, &mut next);
    }
    let mut path = vec![0usize; n];
    path[n - 1] = super::model::TreeEnsemble::argmax(&score);
    for t in (1..n).rev() {
        path[t - 1] = back[t * k + path[t]] as usize;
    }
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    const CLASSES: [i64; 12] = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12];
    const STEP_S: f64 = 0.32;

    fn onehot(c: i64, p: f64) -> Vec<f64> {
        CLASSES
            .iter()
            .map(|&k| if k == c { p } else { (1.0 - p) / 11.0 })
            .collect()
    }

    fn durations(activity_mean_s: f64, transition_min_s: f64, transition_mean_s: f64) -> Durations {
        Durations {
            activity_mean_s,
            transition_min_s,
            transition_mean_s,
        }
    }

    /// Stay probability 0.95 for every class, one state each (the decoder before durations).
    fn flat() -> DurationModel {
        DurationModel::new(&CLASSES, STEP_S, &durations(6.4, STEP_S, 6.4)).unwrap()
    }

    fn decode(m: &DurationModel, prob: &[Vec<f64>]) -> Vec<i64> {
        m.decode(prob, 0.01)
            .unwrap()
            .iter()
            .map(|&i| CLASSES[i])
            .collect()
    }

    #[test]
    fn rows_are_distributions_and_the_mean_durations_hold() {
        let d = durations(20.0, 1.6, 3.5);
        let m = DurationModel::new(&CLASSES, STEP_S, &d).unwrap();
        assert_eq!(m.class_of.len(), 6 + 6 * 5);
        for row in &m.log_a {
            let s: f64 = row.iter().map(|v| v.exp()).sum();
            assert!((s - 1.0).abs() < 1e-12);
        }
        // Expected windows in a class = forced chain + geometric tail of its last state.
        for (ci, &c) in CLASSES.iter().enumerate() {
            let f = m.first[ci];
            let n = m.class_of.iter().filter(|&&x| x == ci).count();
            let stay = m.log_a[f + n - 1][f + n - 1].exp();
            let mean_s = ((n - 1) as f64 + 1.0 / (1.0 - stay)) * STEP_S;
            let want = if is_transition(c) { 3.5 } else { 20.0 };
            assert!((mean_s - want).abs() < 1e-6, "class {c}: {mean_s}");
        }
        let flat = flat();
        assert_eq!(flat.class_of.len(), 12);
        assert!((flat.log_a[0][0].exp() - 0.95).abs() < 1e-9);
    }

    #[test]
    fn standing_then_sitting_needs_a_transition() {
        // Standing, then two windows that look like stand-to-sit, then windows that the
        // per-window classifier half-believes are standing: the physics keeps them sitting.
        let mut prob = vec![onehot(5, 0.9); 10];
        prob.extend(vec![onehot(7, 0.9); 2]);
        for _ in 0..10 {
            let mut p = onehot(4, 0.45);
            p[4] = 0.5; // standing slightly ahead
            prob.push(p);
        }
        let path = decode(&flat(), &prob);
        assert_eq!(&path[..10], &[5; 10]);
        assert_eq!(&path[10..12], &[7, 7]);
        assert_eq!(&path[12..], &[4; 10], "{path:?}");
        // Per-window argmax would have called them standing.
        assert!(prob[12..]
            .iter()
            .all(|p| super::super::model::TreeEnsemble::argmax(p) == 4));
    }

    #[test]
    fn a_transition_lasts_at_least_its_minimum() {
        // One window of stand-to-sit evidence between standing and sitting: with a 1.6 s
        // minimum the decoder labels five windows of transition (the neighbours are ambiguous
        // enough to give up), with none it labels one.
        let mut prob = vec![onehot(5, 0.9); 10];
        for _ in 0..2 {
            prob.push(onehot(5, 0.5));
        }
        prob.push(onehot(7, 0.9));
        for _ in 0..2 {
            prob.push(onehot(4, 0.5));
        }
        prob.extend(vec![onehot(4, 0.9); 10]);
        let m = DurationModel::new(&CLASSES, STEP_S, &durations(20.0, 1.6, 3.5)).unwrap();
        let path = decode(&m, &prob);
        assert_eq!(path.iter().filter(|&&c| c == 7).count(), 5, "{path:?}");
        assert_eq!(
            decode(&flat(), &prob).iter().filter(|&&c| c == 7).count(),
            1
        );
    }

    #[test]
    fn empty_and_single() {
        let m = flat();
        assert!(m.decode(&[], 0.01).unwrap().is_empty());
        assert_eq!(m.decode(&[onehot(6, 0.8)], 0.01).unwrap(), vec![5]);
    }

    #[test]
    fn bad_durations_name_the_parameter() {
        let e = DurationModel::new(&CLASSES, STEP_S, &durations(20.0, 3.2, 3.0))
            .err()
            .unwrap();
        assert!(e.message.contains("transition_mean_s"), "{}", e.message);
        let e = DurationModel::new(&CLASSES, STEP_S, &durations(0.3, 1.6, 3.5))
            .err()
            .unwrap();
        assert!(e.message.contains("activity_mean_s"), "{}", e.message);
        assert!(DurationModel::new(&CLASSES, STEP_S, &durations(f64::NAN, 1.6, 3.5)).is_err());
    }

    #[test]
    fn a_nan_probability_is_an_error_naming_the_window() {
        let m = flat();
        let mut prob = vec![onehot(5, 0.9); 4];
        prob[2][3] = f64::NAN;
        let e = m.decode(&prob, 0.01).unwrap_err();
        assert!(
            e.message.contains("window 2") && e.message.contains("class 3"),
            "{}",
            e.message
        );
        prob[2][3] = 1.5;
        assert!(m
            .decode(&prob, 0.01)
            .unwrap_err()
            .message
            .contains("window 2"));
        let e = m.decode(&[vec![0.5; 3]], 0.01).unwrap_err();
        assert!(e.message.contains("window 0 has 3"), "{}", e.message);
        assert!(m.decode(&[onehot(5, 0.9)], f64::NAN).is_err());
    }
}
