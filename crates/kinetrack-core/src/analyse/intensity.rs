//! Activity intensity as GGIR computes it: ENMO (Euclidean norm minus one g, negatives set to
//! zero) averaged per epoch in mg, time in intensity bands by cut-points, and L5/M10-style
//! least / most active windows. Epochs lie on an absolute grid (`floor(t / epoch_s)`), so a
//! recording processed in chunks cut on epoch boundaries gives the same epochs as one run.

use serde::{Deserialize, Serialize};

use crate::error::{check, Error, Result};
use crate::GRAVITY_M_S2;

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EnmoEpochs {
    pub index: Vec<i64>,
    pub enmo_mg: Vec<f64>,
    pub n_samples: Vec<u32>,
}

/// Mean ENMO (mg) of each epoch that has samples.
pub fn enmo_epochs(time_s: &[f64], acc_m_s2: &[[f64; 3]], epoch_s: f64) -> Result<EnmoEpochs> {
    if !(epoch_s > 0.0 && epoch_s.is_finite()) {
        return Err(Error::value(format!(
            "epoch_s must be positive; got {epoch_s}"
        )));
    }
    check::same_len("time_s", time_s.len(), "acc_m_s2", acc_m_s2.len())?;
    check::increasing_time(time_s)?;
    check::finite3("acc_m_s2", acc_m_s2)?;
    let mut out = EnmoEpochs::default();
    let mut i = 0;
    while i < time_s.len() {
        let k = (time_s[i] / epoch_s).floor() as i64;
        let (mut s, mut j) = (0.0, i);
        while j < time_s.len() && (time_s[j] / epoch_s).floor() as i64 == k {
            let a = &acc_m_s2[j];
            let g = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt() / GRAVITY_M_S2;
            s += (g - 1.0).max(0.0);
            j += 1;
        }
        out.index.push(k);
        out.enmo_mg.push(1000.0 * s / (j - i) as f64);
        out.n_samples.push((j - i) as u32);
        i = j;
    }
    Ok(out)
}

/// Band of each value: 0 below cut_points[0], 1 up to cut_points[1], …; cut-points increasing.
pub fn intensity_bands(enmo_mg: &[f64], cut_points_mg: &[f64]) -> Result<Vec<u8>> {
    if cut_points_mg.windows(2).any(|w| !(w[1] > w[0]))
        || cut_points_mg.iter().any(|c| !c.is_finite())
    {
        return Err(Error::value(format!(
            "cut-points must be finite and increasing; got {cut_points_mg:?}"
        )));
    }
    Ok(enmo_mg
        .iter()
        .map(|&v| cut_points_mg.iter().filter(|&&c| v >= c).count() as u8)
        .collect())
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActiveWindow {
    /// First epoch of the window (position in the input).
    pub start: usize,
    pub mean: f64,
}

/// Least and most active windows of `window` consecutive values (L5 / M10 on hourly or epoch
/// values of one day); NaN values (non-wear, gaps) are skipped, and a window needs at least
/// two thirds of its values. None if no window qualifies.
pub fn least_most_active(
    values: &[f64],
    window: usize,
) -> Result<Option<(ActiveWindow, ActiveWindow)>> {
    if window == 0 {
        return Err(Error::value("window must be at least one epoch"));
    }
    if values.len() < window {
        return Ok(None);
    }
    let need = (2 * window).div_ceil(3);
    let (mut s, mut n) = (0.0, 0usize);
    let add = |v: f64, s: &mut f64, n: &mut usize, sign: f64| {
        if v.is_finite() {
            *s += sign * v;
            if sign > 0.0 {
                *n += 1
            } else {
                *n -= 1
            }
        }
    };
    let mut best: Option<(ActiveWindow, ActiveWindow)> = None;
    for i in 0..values.len() {
        add(values[i], &mut s, &mut n, 1.0);
        if i >= window {
            add(values[i - window], &mut s, &mut n, -1.0);
        }
        if i + 1 >= window && n >= need {
            let w = ActiveWindow {
                start: i + 1 - window,
                mean: s / n as f64,
            };
            best = Some(match best {
                None => (w, w),
                Some((lo, hi)) => (
                    if w.mean < lo.mean { w } else { lo },
                    if w.mean > hi.mean { w } else { hi },
                ),
            });
        }
    }
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enmo_of_rest_is_zero_and_of_a_known_norm_is_exact() {
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.01).collect();
        let rest = vec![[0.0, 0.0, GRAVITY_M_S2]; 1000];
        let e = enmo_epochs(&t, &rest, 5.0).unwrap();
        assert_eq!(e.index, vec![0, 1]);
        assert!(e.enmo_mg.iter().all(|v| v.abs() < 1e-9));
        // |a| = 1.2 g half the time, 0.8 g the other half: ENMO = 100 mg (negatives are zero).
        let a: Vec<[f64; 3]> = (0..1000)
            .map(|i| [0.0, if i % 2 == 0 { 1.2 } else { 0.8 } * GRAVITY_M_S2, 0.0])
            .collect();
        let e = enmo_epochs(&t, &a, 5.0).unwrap();
        assert!((e.enmo_mg[0] - 100.0).abs() < 1e-9);
    }

    #[test]
    fn bands_and_windows() {
        assert_eq!(
            intensity_bands(&[10.0, 50.0, 100.0, 300.0], &[47.4, 69.1, 258.7]).unwrap(),
            vec![0, 1, 2, 3]
        );
        assert!(intensity_bands(&[1.0], &[5.0, 2.0]).is_err());
        let v = [5.0, 1.0, 1.0, 9.0, 9.0, f64::NAN, 3.0];
        let (lo, hi) = least_most_active(&v, 2).unwrap().unwrap();
        assert_eq!((lo.start, lo.mean), (1, 1.0));
        assert_eq!((hi.start, hi.mean), (3, 9.0));
        assert!(least_most_active(&v, 10).unwrap().is_none());
    }
}
