//! Accelerometer calibration from static poses ("six-position" or more orientations).
//!
//! At rest an ideal accelerometer reads |a| = g0 in every orientation. With readings `a_k`
//! (m/s², the current profile's output averaged over a static pose) we fit
//! `a_true = T · (a − b)` minimising `Σ (|T (a_k − b)| − g0)²` by Levenberg–Marquardt.
//! A rotation of T is unobservable (|R w| = |w|), so T is upper triangular: the sensor's x axis
//! defines the frame, y lies in the x–y plane. Models:
//! - `Diagonal`: offset + per-axis scale (6 unknowns, ≥ 6 poses);
//! - `Full`: offset + scale + misalignment (9 unknowns, ≥ 9 poses).
//!
//! Poses that do not span the sphere leave some unknowns unobservable; the condition number of
//! the Jacobian at the solution measures that and too large a value is an error, not a result.

use super::linalg::{solve, sym_eigenvalues, Mat3};
use crate::error::{check, Error, Result};
use crate::GRAVITY_M_S2;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    Diagonal,
    Full,
    /// `Full` when there are ≥ 9 poses and they determine it, else `Diagonal`.
    Auto,
}

impl Model {
    pub fn parse(name: &str) -> Result<Model> {
        match name {
            "diagonal" => Ok(Model::Diagonal),
            "full" => Ok(Model::Full),
            "auto" => Ok(Model::Auto),
            other => Err(Error::value(format!(
                "unknown six-position model '{other}' (known: auto, diagonal, full)"
            ))),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Model::Diagonal => "diagonal",
            Model::Full => "full",
            Model::Auto => "auto",
        }
    }
    fn unknowns(self) -> usize {
        if self == Model::Full {
            9
        } else {
            6
        }
    }
}

/// Largest accepted condition number of the (g-normalised) Jacobian: beyond it the poses do not
/// determine the unknowns (e.g. all poses near one orientation).
pub const MAX_CONDITION: f64 = 100.0;

#[derive(Debug, Clone, PartialEq)]
pub struct SixPositionFit {
    pub model: Model,
    /// `b`, m/s².
    pub offset_m_s2: [f64; 3],
    /// `T` (upper triangular; diagonal for `Model::Diagonal`).
    pub matrix: Mat3,
    /// Per pose: |T (a_k − b)| − g0, m/s².
    pub residual_m_s2: Vec<f64>,
    pub residual_rms_m_s2: f64,
    pub residual_max_m_s2: f64,
    /// Before the fit: the same statistics of |a_k| − g0.
    pub initial_rms_m_s2: f64,
    pub condition: f64,
    pub iterations: usize,
}

// Parameter vector: [b0, b1, b2, t00, t11, t22, t01, t02, t12].
fn matrix_of(p: &[f64]) -> Mat3 {
    let (t01, t02, t12) = if p.len() == 9 {
        (p[6], p[7], p[8])
    } else {
        (0.0, 0.0, 0.0)
    };
    [[p[3], t01, t02], [0.0, p[4], t12], [0.0, 0.0, p[5]]]
}

fn residuals(p: &[f64], a: &[[f64; 3]], jac: Option<&mut Vec<f64>>) -> Vec<f64> {
    let t = matrix_of(p);
    let n = p.len();
    let mut r = Vec::with_capacity(a.len());
    let mut j = jac;
    if let Some(j) = j.as_deref_mut() {
        j.clear();
    }
    for ak in a {
        let v = [ak[0] - p[0], ak[1] - p[1], ak[2] - p[2]];
        let w: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|k| t[i][k] * v[k]).sum())
            .collect();
        let norm = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt().max(1e-300);
        r.push(norm - 1.0);
        if let Some(j) = j.as_deref_mut() {
            // d|w|/db = −Tᵀ w/|w|, d|w|/dT_ij = w_i v_j / |w|.
            for c in 0..3 {
                j.push(-(0..3).map(|i| t[i][c] * w[i]).sum::<f64>() / norm);
            }
            j.push(w[0] * v[0] / norm);
            j.push(w[1] * v[1] / norm);
            j.push(w[2] * v[2] / norm);
            if n == 9 {
                j.push(w[0] * v[1] / norm);
                j.push(w[0] * v[2] / norm);
                j.push(w[1] * v[2] / norm);
            }
        }
    }
    r
}

fn normal_matrix(jac: &[f64], n: usize) -> Vec<f64> {
    let rows = jac.len() / n;
    let mut h = vec![0.0; n * n];
    for k in 0..rows {
        let row = &jac[k * n..(k + 1) * n];
        for i in 0..n {
            for l in 0..n {
                h[i * n + l] += row[i] * row[l];
            }
        }
    }
    h
}

fn fit_model(a_g: &[[f64; 3]], model: Model) -> Result<(Vec<f64>, f64, usize)> {
    let n = model.unknowns();
    if a_g.len() < n {
        return Err(Error::value(format!(
            "the {} accelerometer model has {n} unknowns and needs at least {n} static poses; got {}",
            model.name(),
            a_g.len()
        )));
    }
    let mean_norm = a_g
        .iter()
        .map(|a| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt())
        .sum::<f64>()
        / a_g.len() as f64;
    let mut p = vec![0.0; n];
    for i in 3..6 {
        p[i] = 1.0 / mean_norm;
    }
    let mut jac = Vec::new();
    let mut r = residuals(&p, a_g, Some(&mut jac));
    let mut cost: f64 = r.iter().map(|x| x * x).sum();
    let mut lambda = 1e-3;
    let mut iterations = 0;
    for it in 0..200 {
        iterations = it + 1;
        let h = normal_matrix(&jac, n);
        let mut grad = vec![0.0; n];
        for (k, rk) in r.iter().enumerate() {
            for i in 0..n {
                grad[i] -= jac[k * n + i] * rk;
            }
        }
        let mut damped = h.clone();
        for i in 0..n {
            damped[i * n + i] += lambda * h[i * n + i].max(1e-12);
        }
        let Some(step) = solve(n, &damped, &grad) else {
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
            continue;
        };
        let trial: Vec<f64> = p.iter().zip(&step).map(|(a, b)| a + b).collect();
        let r_trial = residuals(&trial, a_g, None);
        let cost_trial: f64 = r_trial.iter().map(|x| x * x).sum();
        if cost_trial < cost {
            let step_norm = step.iter().map(|s| s * s).sum::<f64>().sqrt();
            p = trial;
            r = residuals(&p, a_g, Some(&mut jac));
            let improved = cost - cost_trial;
            cost = cost_trial;
            lambda = (lambda / 3.0).max(1e-12);
            if step_norm < 1e-12 || improved < 1e-20 * cost.max(1e-30) {
                break;
            }
        } else {
            lambda *= 4.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    let ev = sym_eigenvalues(n, &normal_matrix(&jac, n));
    let condition = if ev[0] > 0.0 {
        (ev[n - 1] / ev[0]).sqrt()
    } else {
        f64::INFINITY
    };
    Ok((p, condition, iterations))
}

/// Fit from per-pose mean accelerometer readings (K, 3) in m/s².
pub fn fit(mean_acc_m_s2: &[[f64; 3]], model: Model) -> Result<SixPositionFit> {
    check::finite3("mean_acc_m_s2", mean_acc_m_s2)?;
    if mean_acc_m_s2.is_empty() {
        return Err(Error::shape("mean_acc_m_s2 is empty: no static poses"));
    }
    let a_g: Vec<[f64; 3]> = mean_acc_m_s2
        .iter()
        .map(|a| a.map(|x| x / GRAVITY_M_S2))
        .collect();
    let norms: Vec<f64> = a_g
        .iter()
        .map(|a| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt())
        .collect();
    let mean_norm = norms.iter().sum::<f64>() / norms.len() as f64;
    if !(0.5..2.0).contains(&mean_norm) {
        return Err(Error::value(format!(
            "static poses have a mean |a| of {:.3} m/s², expected about {GRAVITY_M_S2} m/s²: \
             readings must be specific force in m/s² (not g, not counts)",
            mean_norm * GRAVITY_M_S2
        )));
    }
    let chosen = match model {
        Model::Auto if a_g.len() >= 9 => match fit_model(&a_g, Model::Full) {
            Ok(r) if r.1 <= MAX_CONDITION => Some((Model::Full, r)),
            _ => None,
        },
        _ => None,
    };
    let (model, (p, condition, iterations)) = match chosen {
        Some(c) => c,
        None => {
            let m = if model == Model::Full {
                Model::Full
            } else {
                Model::Diagonal
            };
            (m, fit_model(&a_g, m)?)
        }
    };
    if !(condition <= MAX_CONDITION) {
        return Err(Error::value(format!(
            "static poses are degenerate for the {} accelerometer model: condition number {condition:.3e} \
             (limit {MAX_CONDITION}); use poses spread over the sphere, e.g. each axis pointing up and down",
            model.name()
        )));
    }
    let residual_m_s2: Vec<f64> = residuals(&p, &a_g, None)
        .iter()
        .map(|r| r * GRAVITY_M_S2)
        .collect();
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let initial: Vec<f64> = norms.iter().map(|n| (n - 1.0) * GRAVITY_M_S2).collect();
    Ok(SixPositionFit {
        model,
        offset_m_s2: [
            p[0] * GRAVITY_M_S2,
            p[1] * GRAVITY_M_S2,
            p[2] * GRAVITY_M_S2,
        ],
        matrix: matrix_of(&p),
        residual_rms_m_s2: rms(&residual_m_s2),
        residual_max_m_s2: residual_m_s2.iter().fold(0.0, |m, r| m.max(r.abs())),
        initial_rms_m_s2: rms(&initial),
        residual_m_s2,
        condition,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::linalg::{inv3, mat_vec};

    fn poses() -> Vec<[f64; 3]> {
        // 6 axis poses + 8 diagonal poses: unit vectors.
        let mut v = vec![
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        let s = 1.0 / 3f64.sqrt();
        for &x in &[-s, s] {
            for &y in &[-s, s] {
                for &z in &[-s, s] {
                    v.push([x, y, z]);
                }
            }
        }
        v
    }

    #[test]
    fn recovers_a_known_full_model_exactly_without_noise() {
        let t_true = [[1.02, 0.01, -0.02], [0.0, 0.97, 0.015], [0.0, 0.0, 1.01]];
        let b_true = [0.3, -0.2, 0.5];
        let t_inv = inv3(&t_true).unwrap();
        // Reading a = T⁻¹ a_true + b.
        let readings: Vec<[f64; 3]> = poses()
            .iter()
            .map(|u| {
                let r = mat_vec(&t_inv, &u.map(|x| x * GRAVITY_M_S2));
                [r[0] + b_true[0], r[1] + b_true[1], r[2] + b_true[2]]
            })
            .collect();
        let f = fit(&readings, Model::Auto).unwrap();
        assert_eq!(f.model, Model::Full);
        for i in 0..3 {
            assert!(
                (f.offset_m_s2[i] - b_true[i]).abs() < 1e-8,
                "{:?}",
                f.offset_m_s2
            );
            for j in 0..3 {
                assert!(
                    (f.matrix[i][j] - t_true[i][j]).abs() < 1e-9,
                    "{:?}",
                    f.matrix
                );
            }
        }
        assert!(f.residual_rms_m_s2 < 1e-9 && f.initial_rms_m_s2 > 0.1);
    }

    #[test]
    fn degenerate_poses_are_refused() {
        // All poses within 20° of z-up: x/y scales and offsets are barely observable.
        let a: Vec<[f64; 3]> = (0..8)
            .map(|k| {
                let phi = k as f64 * std::f64::consts::PI / 4.0;
                let th = 0.35_f64;
                [
                    th.sin() * phi.cos() * 9.8,
                    th.sin() * phi.sin() * 9.8,
                    th.cos() * 9.8,
                ]
            })
            .collect();
        let e = fit(&a, Model::Diagonal).unwrap_err();
        assert!(e.message.contains("degenerate"), "{}", e.message);
        let e = fit(&a[..4], Model::Diagonal).unwrap_err();
        assert!(e.message.contains("at least 6"), "{}", e.message);
        let g_units: Vec<[f64; 3]> = poses().to_vec();
        assert!(fit(&g_units, Model::Auto)
            .unwrap_err()
            .message
            .contains("m/s²"));
    }
}
