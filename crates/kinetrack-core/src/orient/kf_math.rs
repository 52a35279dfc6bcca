//! Small fixed-size matrix helpers for the error-state Kalman filter and its smoother.
//! Plain arrays (no allocation) keep the per-block cost predictable.

use crate::quat::Vec3;

/// Error-state dimension: orientation error (earth frame), gyro-bias error, velocity error,
/// lever-arm error (sensor frame) — 3 each.
pub const N: usize = 12;
pub type M9 = [[f64; N]; N];
pub type V9 = [f64; N];

pub const ZERO: M9 = [[0.0; N]; N];

pub fn identity() -> M9 {
    let mut m = ZERO;
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

pub fn mul(a: &M9, b: &M9) -> M9 {
    let mut c = ZERO;
    for i in 0..N {
        for k in 0..N {
            let aik = a[i][k];
            if aik == 0.0 {
                continue;
            }
            for j in 0..N {
                c[i][j] += aik * b[k][j];
            }
        }
    }
    c
}

/// a · bᵀ
pub fn mul_t(a: &M9, b: &M9) -> M9 {
    let mut c = ZERO;
    for i in 0..N {
        for j in 0..N {
            let mut s = 0.0;
            for k in 0..N {
                s += a[i][k] * b[j][k];
            }
            c[i][j] = s;
        }
    }
    c
}

pub fn transpose(a: &M9) -> M9 {
    let mut t = ZERO;
    for i in 0..N {
        for j in 0..N {
            t[j][i] = a[i][j];
        }
    }
    t
}

pub fn add(a: &M9, b: &M9) -> M9 {
    let mut c = *a;
    for i in 0..N {
        for j in 0..N {
            c[i][j] += b[i][j];
        }
    }
    c
}

pub fn sub(a: &M9, b: &M9) -> M9 {
    let mut c = *a;
    for i in 0..N {
        for j in 0..N {
            c[i][j] -= b[i][j];
        }
    }
    c
}

pub fn mat_vec(a: &M9, v: &V9) -> V9 {
    let mut out = [0.0; N];
    for i in 0..N {
        let mut s = 0.0;
        for j in 0..N {
            s += a[i][j] * v[j];
        }
        out[i] = s;
    }
    out
}

/// Rounding makes a propagated covariance drift from symmetry; averaging restores it.
pub fn symmetrize(p: &mut M9) {
    for i in 0..N {
        for j in (i + 1)..N {
            let m = 0.5 * (p[i][j] + p[j][i]);
            p[i][j] = m;
            p[j][i] = m;
        }
    }
}

/// Scalar measurement of state component `i` with variance `r`, residual `y`:
/// updates `dx` and `p` in place (Joseph-free form; the scalar case keeps it cheap and stable
/// enough with the symmetrisation done after each block).
pub fn scalar_update(p: &mut M9, dx: &mut V9, i: usize, y: f64, r: f64) {
    let s = p[i][i] + r;
    if !(s > 0.0) {
        return;
    }
    let mut k = [0.0; N];
    for (a, ka) in k.iter_mut().enumerate() {
        *ka = p[a][i] / s;
    }
    let innov = y - dx[i];
    let row_i = p[i];
    for a in 0..N {
        dx[a] += k[a] * innov;
        for b in 0..N {
            p[a][b] -= k[a] * row_i[b];
        }
    }
}

/// Scalar measurement `y ≈ h · x` with variance `r` (y is the residual at dx = 0).
pub fn row_update(p: &mut M9, dx: &mut V9, h: &V9, y: f64, r: f64) {
    let mut ph = [0.0; N];
    for a in 0..N {
        let mut s = 0.0;
        for b in 0..N {
            s += p[a][b] * h[b];
        }
        ph[a] = s;
    }
    let mut s = r;
    let mut hx = 0.0;
    for a in 0..N {
        s += h[a] * ph[a];
        hx += h[a] * dx[a];
    }
    if !(s > 0.0) {
        return;
    }
    let innov = y - hx;
    for a in 0..N {
        let k = ph[a] / s;
        dx[a] += k * innov;
        for b in 0..N {
            p[a][b] -= k * ph[b];
        }
    }
}

/// Lower-triangular Cholesky factor `L` (`A = L Lᵀ`) of a symmetric positive-definite matrix;
/// `None` if it is not positive definite.
pub fn cholesky(a: &M9) -> Option<M9> {
    let mut l = ZERO;
    for i in 0..N {
        for j in 0..=i {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(s > 0.0) {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(l)
}

/// Inverse of a symmetric positive-definite matrix by Cholesky; `None` if it is not.
pub fn spd_inverse(a: &M9) -> Option<M9> {
    let l = cholesky(a)?;
    // Invert L (lower triangular), then A⁻¹ = L⁻ᵀ L⁻¹.
    let mut li = ZERO;
    for i in 0..N {
        li[i][i] = 1.0 / l[i][i];
        for j in 0..i {
            let mut s = 0.0;
            for k in j..i {
                s -= l[i][k] * li[k][j];
            }
            li[i][j] = s / l[i][i];
        }
    }
    let mut inv = ZERO;
    for i in 0..N {
        for j in 0..=i {
            let mut s = 0.0;
            for k in i..N {
                s += li[k][i] * li[k][j];
            }
            inv[i][j] = s;
            inv[j][i] = s;
        }
    }
    Some(inv)
}

/// Rotation matrix of a unit quaternion (sensor→earth).
pub fn rot_matrix(q: &[f64; 4]) -> [[f64; 3]; 3] {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// Cross-product matrix: skew(a) · b = a × b.
pub fn skew(a: &Vec3) -> [[f64; 3]; 3] {
    [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_of_spd_matrix_times_matrix_is_identity() {
        let mut a = ZERO;
        for i in 0..N {
            for j in 0..N {
                a[i][j] = 1.0 / (1.0 + i as f64 + j as f64);
            }
            a[i][i] += 2.0;
        }
        let inv = spd_inverse(&a).unwrap();
        let p = mul(&a, &inv);
        for i in 0..N {
            for j in 0..N {
                let e = if i == j { 1.0 } else { 0.0 };
                assert!((p[i][j] - e).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn non_positive_matrix_has_no_cholesky_inverse() {
        let mut a = identity();
        a[4][4] = -1.0;
        assert!(spd_inverse(&a).is_none());
    }
}
