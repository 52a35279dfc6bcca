//! Orientation error metrics as BROAD defines them: error quaternion in the earth frame
//! `e = q_est ⊗ q_ref*`; total `2·acos(|e_w|)`, heading `2·atan(|e_z / e_w|)`, inclination
//! `2·acos(√(e_w² + e_z²))`. Rows whose reference is not finite (lost markers) give NaN.

use crate::error::{check, Result};
use crate::quat::{self, Quat};

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Errors {
    pub inclination_rad: Vec<f64>,
    pub heading_rad: Vec<f64>,
    pub total_rad: Vec<f64>,
}

pub fn orientation_errors(quat_est: &[Quat], quat_ref: &[Quat]) -> Result<Errors> {
    check::same_len("quat_est", quat_est.len(), "quat_ref", quat_ref.len())?;
    let n = quat_est.len();
    let mut out = Errors {
        inclination_rad: Vec::with_capacity(n),
        heading_rad: Vec::with_capacity(n),
        total_rad: Vec::with_capacity(n),
    };
    for (qe, qr) in quat_est.iter().zip(quat_ref) {
        if !(qe.iter().chain(qr.iter()).all(|v| v.is_finite())) {
            out.inclination_rad.push(f64::NAN);
            out.heading_rad.push(f64::NAN);
            out.total_rad.push(f64::NAN);
            continue;
        }
        let e = quat::mul(&quat::normalize(qe), &quat::conj(&quat::normalize(qr)));
        out.total_rad.push(2.0 * e[0].abs().min(1.0).acos());
        out.heading_rad.push(2.0 * (e[3] / e[0]).abs().atan());
        out.inclination_rad
            .push(2.0 * (e[0] * e[0] + e[3] * e[3]).sqrt().min(1.0).acos());
    }
    Ok(out)
}

/// Root mean square over the rows where `mask` holds and the value is finite; NaN if none.
pub fn rmse(values: &[f64], mask: Option<&[bool]>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for (i, v) in values.iter().enumerate() {
        if mask.is_none_or(|m| m[i]) && v.is_finite() {
            s += v * v;
            n += 1;
        }
    }
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}
