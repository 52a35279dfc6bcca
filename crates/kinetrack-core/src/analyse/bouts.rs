//! Bouts of a per-epoch condition as GGIR defines them: a bout lasts at least `min_s` and the
//! condition holds for at least `min_fraction` of its epochs (MVPA: 10 min, 80 %; sedentary:
//! 30 min, 90 %), and starts and ends on an epoch where it holds.

use crate::error::{Error, Result};

/// (first, last) epoch positions of bouts, increasing, non-overlapping. `flags` are consecutive
/// epochs of `epoch_s`.
pub fn bouts(
    flags: &[bool],
    epoch_s: f64,
    min_s: f64,
    min_fraction: f64,
) -> Result<Vec<(usize, usize)>> {
    if !(epoch_s > 0.0) || !(min_s > 0.0) || !(min_fraction > 0.0) || min_fraction > 1.0 {
        return Err(Error::value(format!(
            "bouts need epoch_s > 0, min_s > 0, 0 < min_fraction ≤ 1; got {epoch_s}, {min_s}, {min_fraction}"
        )));
    }
    let len = (min_s / epoch_s).ceil() as usize;
    let n = flags.len();
    let mut prefix = vec![0usize; n + 1];
    for i in 0..n {
        prefix[i + 1] = prefix[i] + flags[i] as usize;
    }
    let ok = |a: usize, b: usize| {
        (prefix[b + 1] - prefix[a]) as f64 >= min_fraction * (b + 1 - a) as f64
    };
    let mut out = Vec::new();
    let mut i = 0;
    while i + len <= n {
        if !flags[i] || !ok(i, i + len - 1) {
            i += 1;
            continue;
        }
        // Grow while the fraction holds; end on the last epoch where the condition holds.
        let mut end = i + len - 1;
        let mut j = end + 1;
        while j < n && ok(i, j) {
            if flags[j] {
                end = j;
            }
            j += 1;
        }
        while !flags[end] {
            end -= 1;
        }
        out.push((i, end));
        i = end + 1;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bout_tolerates_short_interruptions() {
        // 12 active epochs with one inactive inside, then 3 inactive, then 5 active.
        let mut f = vec![true; 12];
        f[6] = false;
        f.extend([false; 3]);
        f.extend([true; 5]);
        assert_eq!(bouts(&f, 60.0, 600.0, 0.8).unwrap(), vec![(0, 11)]);
        assert_eq!(
            bouts(&f, 60.0, 300.0, 1.0).unwrap(),
            vec![(0, 5), (7, 11), (15, 19)]
        );
        assert!(bouts(&f, 60.0, 6000.0, 0.8).unwrap().is_empty());
        assert!(bouts(&f, 0.0, 600.0, 0.8).is_err());
    }
}
