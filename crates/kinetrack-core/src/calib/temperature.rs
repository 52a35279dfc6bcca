//! Gyro bias as a low-order polynomial of temperature, fitted per axis from rest data.
//!
//! At rest the gyro should read zero (Earth's rotation, 7.3e-5 rad/s, is below the thesis
//! device's resolution of 6.4e-4 rad/s per count and is ignored). What it reads instead is its
//! bias; we fit `b_i(T_i) = c0 + c1 (T_i − ref_c) + c2 (T_i − ref_c)²` by least squares, with the
//! abscissa centred on the data's mean for conditioning and re-expanded about `ref_c`.

use super::linalg::solve;
use crate::error::{check, Error, Result};

/// Temperature span below which a slope is not determined (°C, per degree of the polynomial).
pub const MIN_SPAN_C_PER_DEGREE: f64 = 1.0;

#[derive(Debug, Clone, PartialEq)]
pub struct TemperatureFit {
    pub degree: usize,
    pub ref_c: f64,
    /// c0, rad/s: bias at `ref_c`.
    pub bias_rad_s: [f64; 3],
    /// c1, rad/s per °C.
    pub slope_rad_s_per_c: [f64; 3],
    /// c2, rad/s per °C².
    pub curvature_rad_s_per_c2: [f64; 3],
    pub residual_rms_rad_s: [f64; 3],
    /// RMS of the rest data before the fit (how much the model removes).
    pub initial_rms_rad_s: [f64; 3],
    pub temp_min_c: [f64; 3],
    pub temp_max_c: [f64; 3],
    pub n: usize,
}

pub fn fit(
    temp_c: &[[f64; 3]],
    gyr_rad_s: &[[f64; 3]],
    degree: usize,
    ref_c: f64,
) -> Result<TemperatureFit> {
    check::same_len("temp_c", temp_c.len(), "gyr_rad_s", gyr_rad_s.len())?;
    check::finite3("temp_c", temp_c)?;
    check::finite3("gyr_rad_s", gyr_rad_s)?;
    check::gyro_units_rad_s("gyr_rad_s", gyr_rad_s)?;
    if degree > 2 {
        return Err(Error::value(format!(
            "temperature model degree must be 0, 1 or 2; got {degree}"
        )));
    }
    if !ref_c.is_finite() {
        return Err(Error::value("ref_c is not finite"));
    }
    let n = temp_c.len();
    let unknowns = degree + 1;
    if n < unknowns + 2 {
        return Err(Error::shape(format!(
            "a degree-{degree} temperature fit needs at least {} rest samples; got {n}",
            unknowns + 2
        )));
    }
    let mut out = TemperatureFit {
        degree,
        ref_c,
        bias_rad_s: [0.0; 3],
        slope_rad_s_per_c: [0.0; 3],
        curvature_rad_s_per_c2: [0.0; 3],
        residual_rms_rad_s: [0.0; 3],
        initial_rms_rad_s: [0.0; 3],
        temp_min_c: [0.0; 3],
        temp_max_c: [0.0; 3],
        n,
    };
    for axis in 0..3 {
        let t: Vec<f64> = temp_c.iter().map(|r| r[axis]).collect();
        let y: Vec<f64> = gyr_rad_s.iter().map(|r| r[axis]).collect();
        let lo = t.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = t.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        out.temp_min_c[axis] = lo;
        out.temp_max_c[axis] = hi;
        let need = MIN_SPAN_C_PER_DEGREE * degree as f64;
        if hi - lo < need {
            return Err(Error::value(format!(
                "rest temperatures of gyro axis {axis} span only {:.2} °C ({lo:.2} to {hi:.2}); a degree-{degree} \
                 bias model needs at least {need:.1} °C — record while the device warms up",
                hi - lo
            )));
        }
        let mean_t = t.iter().sum::<f64>() / n as f64;
        let mut ata = vec![0.0; unknowns * unknowns];
        let mut aty = vec![0.0; unknowns];
        for (ti, yi) in t.iter().zip(&y) {
            let x = ti - mean_t;
            let basis = [1.0, x, x * x];
            for i in 0..unknowns {
                aty[i] += basis[i] * yi;
                for j in 0..unknowns {
                    ata[i * unknowns + j] += basis[i] * basis[j];
                }
            }
        }
        let c = solve(unknowns, &ata, &aty).ok_or_else(|| {
            Error::value(format!("temperature fit of gyro axis {axis} is singular"))
        })?;
        let c = [
            c[0],
            c.get(1).copied().unwrap_or(0.0),
            c.get(2).copied().unwrap_or(0.0),
        ];
        // Re-expand about ref_c: x_mean = x_ref − d with d = mean_t − ref_c.
        let d = mean_t - ref_c;
        out.bias_rad_s[axis] = c[0] - c[1] * d + c[2] * d * d;
        out.slope_rad_s_per_c[axis] = c[1] - 2.0 * c[2] * d;
        out.curvature_rad_s_per_c2[axis] = c[2];
        let rms = |f: &dyn Fn(f64) -> f64| {
            (t.iter()
                .zip(&y)
                .map(|(ti, yi)| (yi - f(*ti)).powi(2))
                .sum::<f64>()
                / n as f64)
                .sqrt()
        };
        out.residual_rms_rad_s[axis] = rms(&|ti| {
            let x = ti - mean_t;
            c[0] + c[1] * x + c[2] * x * x
        });
        out.initial_rms_rad_s[axis] = rms(&|_| 0.0);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_quadratic_about_a_reference_outside_the_data() {
        let temp: Vec<[f64; 3]> = (0..200)
            .map(|k| {
                let t = 30.0 + k as f64 * 0.05;
                [t, t + 0.5, t - 0.5]
            })
            .collect();
        let truth = |t: f64, a: usize| {
            0.01 * (a as f64 + 1.0) + 2e-4 * (t - 25.0) - 3e-6 * (t - 25.0).powi(2)
        };
        let gyr: Vec<[f64; 3]> = temp
            .iter()
            .map(|r| [truth(r[0], 0), truth(r[1], 1), truth(r[2], 2)])
            .collect();
        let f = fit(&temp, &gyr, 2, 25.0).unwrap();
        for a in 0..3 {
            assert!((f.bias_rad_s[a] - 0.01 * (a as f64 + 1.0)).abs() < 1e-10);
            assert!((f.slope_rad_s_per_c[a] - 2e-4).abs() < 1e-11);
            assert!((f.curvature_rad_s_per_c2[a] + 3e-6).abs() < 1e-12);
            assert!(f.residual_rms_rad_s[a] < 1e-12);
        }
        let flat: Vec<[f64; 3]> = vec![[25.0; 3]; 50];
        assert!(fit(&flat, &gyr[..50], 1, 25.0)
            .unwrap_err()
            .message
            .contains("span only"));
    }
}
