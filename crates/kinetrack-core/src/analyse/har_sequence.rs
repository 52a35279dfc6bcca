//! Temporal decoding of the activity windows: the most probable label sequence (Viterbi) under
//! a transition model that respects how postures change — sitting becomes standing only through
//! a sit-to-stand transition, lying is left only by getting up, walking and the stairs follow
//! standing. Window probabilities act as emissions (the forest's posteriors, floored; flat
//! priors: the protocol's class frequencies say nothing about a patient's day).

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

/// Probability of a move the physics forbids (not zero: a recording may start or resume
/// mid-transition, and a sensor can be taken off and put on again).
pub const FORBIDDEN_PROBABILITY: f64 = 1e-12;

/// Log transition matrix over `classes` (row: from, column: to); each row sums to one.
pub fn log_transitions(classes: &[i64], stay_probability: f64) -> Vec<Vec<f64>> {
    let k = classes.len();
    let mut a = vec![vec![FORBIDDEN_PROBABILITY; k]; k];
    for (i, &c) in classes.iter().enumerate() {
        a[i][i] = stay_probability;
        let to: Vec<usize> = match allowed_moves(c) {
            Some(m) => (0..k).filter(|&j| m.contains(&classes[j])).collect(),
            None => (0..k).filter(|&j| j != i).collect(),
        };
        for &j in &to {
            a[i][j] = (1.0 - stay_probability) / to.len() as f64;
        }
        let s: f64 = a[i].iter().sum();
        a[i].iter_mut().for_each(|v| *v = (*v / s).ln());
    }
    a
}

/// Index of the most probable class per window; `prob` rows are window probabilities (one
/// per class of `log_a`, in 0..=1: a NaN would otherwise become the floor unseen).
pub fn viterbi(prob: &[Vec<f64>], log_a: &[Vec<f64>], emission_floor: f64) -> Result<Vec<usize>> {
    let k = log_a.len();
    if !(emission_floor > 0.0 && emission_floor <= 1.0) {
        return Err(Error::value(format!(
            "emission_floor must be in (0, 1]; got {emission_floor}"
        )));
    }
    if k == 0 || k > u16::MAX as usize || log_a.iter().any(|r| r.len() != k) {
        return Err(Error::shape(format!(
            "the transition matrix must be square with 1..=65535 classes; got {k} rows"
        )));
    }
    for (t, row) in prob.iter().enumerate() {
        if row.len() != k {
            return Err(Error::shape(format!(
                "window {t} has {} probabilities for {k} classes",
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
    let emit = |t: usize, j: usize| prob[t][j].max(emission_floor).ln();
    let mut score: Vec<f64> = (0..k).map(|j| emit(0, j)).collect();
    let mut back = vec![0u16; n * k];
    let mut next = vec![0.0; k];
    for t in 1..n {
        for j in 0..k {
            let (mut best, mut arg) = (f64::NEG_INFINITY, 0usize);
            for i in 0..k {
                let v = score[i] + log_a[i][j];
                if v > best {
                    best = v;
                    arg = i;
                }
            }
            next[j] = best + emit(t, j);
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

    fn onehot(c: i64, p: f64) -> Vec<f64> {
        CLASSES
            .iter()
            .map(|&k| if k == c { p } else { (1.0 - p) / 11.0 })
            .collect()
    }

    #[test]
    fn rows_are_distributions() {
        for row in log_transitions(&CLASSES, 0.95) {
            let s: f64 = row.iter().map(|v| v.exp()).sum();
            assert!((s - 1.0).abs() < 1e-12);
        }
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
        let a = log_transitions(&CLASSES, 0.95);
        let path: Vec<i64> = viterbi(&prob, &a, 0.01)
            .unwrap()
            .iter()
            .map(|&i| CLASSES[i])
            .collect();
        assert_eq!(&path[..10], &[5; 10]);
        assert_eq!(&path[10..12], &[7, 7]);
        assert_eq!(&path[12..], &[4; 10], "{path:?}");
        // Per-window argmax would have called them standing.
        assert!(prob[12..]
            .iter()
            .all(|p| super::super::model::TreeEnsemble::argmax(p) == 4));
    }

    #[test]
    fn empty_and_single() {
        let a = log_transitions(&CLASSES, 0.95);
        assert!(viterbi(&[], &a, 0.01).unwrap().is_empty());
        assert_eq!(viterbi(&[onehot(6, 0.8)], &a, 0.01).unwrap(), vec![5]);
    }

    #[test]
    fn a_nan_probability_is_an_error_naming_the_window() {
        let a = log_transitions(&CLASSES, 0.95);
        let mut prob = vec![onehot(5, 0.9); 4];
        prob[2][3] = f64::NAN;
        let e = viterbi(&prob, &a, 0.01).unwrap_err();
        assert!(
            e.message.contains("window 2") && e.message.contains("class 3"),
            "{}",
            e.message
        );
        prob[2][3] = 1.5;
        assert!(viterbi(&prob, &a, 0.01)
            .unwrap_err()
            .message
            .contains("window 2"));
        let e = viterbi(&[vec![0.5; 3]], &a, 0.01).unwrap_err();
        assert!(e.message.contains("window 0 has 3"), "{}", e.message);
        assert!(viterbi(&[onehot(5, 0.9)], &a, f64::NAN).is_err());
    }
}
