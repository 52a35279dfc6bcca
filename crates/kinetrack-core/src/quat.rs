//! Quaternion and vector math on plain arrays.
//!
//! Hamilton product, scalar first `[w, x, y, z]`; a quaternion `q` maps sensor to earth:
//! `v_earth = rotate(q, v_sensor)`. Plain arrays keep the hot loops free of abstractions.

pub type Quat = [f64; 4];
pub type Vec3 = [f64; 3];

pub const IDENTITY: Quat = [1.0, 0.0, 0.0, 0.0];

#[inline]
pub fn mul(a: &Quat, b: &Quat) -> Quat {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

#[inline]
pub fn conj(q: &Quat) -> Quat {
    [q[0], -q[1], -q[2], -q[3]]
}

#[inline]
pub fn norm(q: &Quat) -> f64 {
    (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt()
}

/// Unit quaternion; a zero or non-finite input returns the identity rather than NaN.
#[inline]
pub fn normalize(q: &Quat) -> Quat {
    let n = norm(q);
    if !(n > 0.0) || !n.is_finite() {
        return IDENTITY;
    }
    [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
}

/// `q ⊗ (0, v) ⊗ q*` without forming the products.
#[inline]
pub fn rotate(q: &Quat, v: &Vec3) -> Vec3 {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    // t = 2 (q_vec × v)
    let tx = 2.0 * (y * v[2] - z * v[1]);
    let ty = 2.0 * (z * v[0] - x * v[2]);
    let tz = 2.0 * (x * v[1] - y * v[0]);
    [
        v[0] + w * tx + (y * tz - z * ty),
        v[1] + w * ty + (z * tx - x * tz),
        v[2] + w * tz + (x * ty - y * tx),
    ]
}

/// Inverse rotation: `q* ⊗ (0, v) ⊗ q` (earth to sensor).
#[inline]
pub fn rotate_inv(q: &Quat, v: &Vec3) -> Vec3 {
    rotate(&conj(q), v)
}

/// Rotation by `angle_rad` about unit `axis`.
pub fn from_axis_angle(axis: &Vec3, angle_rad: f64) -> Quat {
    let n = vnorm(axis);
    if !(n > 0.0) {
        return IDENTITY;
    }
    let (s, c) = (0.5 * angle_rad).sin_cos();
    [c, s * axis[0] / n, s * axis[1] / n, s * axis[2] / n]
}

/// Quaternion of a rotation vector (axis × angle, rad); exact for any magnitude.
pub fn from_rotvec(r: &Vec3) -> Quat {
    let angle = vnorm(r);
    if angle < 1e-12 {
        // Second-order series keeps small steps accurate and avoids 0/0.
        let q = [
            1.0 - angle * angle / 8.0,
            0.5 * r[0],
            0.5 * r[1],
            0.5 * r[2],
        ];
        return normalize(&q);
    }
    from_axis_angle(r, angle)
}

/// Rotation vector (axis × angle, rad, angle in [0, π]) of a unit quaternion.
pub fn to_rotvec(q: &Quat) -> Vec3 {
    let q = if q[0] < 0.0 {
        [-q[0], -q[1], -q[2], -q[3]]
    } else {
        *q
    };
    let s = (q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if s < 1e-12 {
        return [2.0 * q[1], 2.0 * q[2], 2.0 * q[3]];
    }
    let angle = 2.0 * s.atan2(q[0]);
    [q[1] / s * angle, q[2] / s * angle, q[3] / s * angle]
}

/// Shortest rotation taking direction `from` onto direction `to` (both non-zero).
pub fn from_two_vectors(from: &Vec3, to: &Vec3) -> Quat {
    let a = vscale(from, 1.0 / vnorm(from));
    let b = vscale(to, 1.0 / vnorm(to));
    let d = dot(&a, &b);
    if d < -1.0 + 1e-12 {
        // Antiparallel: any axis perpendicular to `a` works; pick the most stable one.
        let helper = if a[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let axis = cross(&a, &helper);
        return from_axis_angle(&axis, std::f64::consts::PI);
    }
    let c = cross(&a, &b);
    normalize(&[1.0 + d, c[0], c[1], c[2]])
}

/// Orientation whose "up" matches a specific-force vector measured at rest (heading zero).
/// The earth z axis (up) is the direction the accelerometer reads at rest.
pub fn from_gravity(acc_sensor: &Vec3) -> Quat {
    // q maps sensor→earth, so it must rotate the measured up direction onto +z.
    from_two_vectors(acc_sensor, &[0.0, 0.0, 1.0])
}

/// Largest specific force a body-worn accelerometer can report, m/s² (≈ 1000 g; shock-rated
/// parts top out near 400 g). Larger is not a measurement.
pub const MAX_SPECIFIC_FORCE_M_S2: f64 = 1.0e4;
/// Smallest specific force that still has a direction, m/s² (free fall reads ≈ 0).
pub const MIN_SPECIFIC_FORCE_M_S2: f64 = 1.0e-3;

/// `from_gravity` for measured rows: refuses a row that is not finite, has no direction (≈ 0,
/// e.g. free fall) or is beyond any accelerometer (`MAX_SPECIFIC_FORCE_M_S2`), naming the row.
pub fn from_gravity_checked(rows: &[Vec3]) -> crate::Result<Vec<Quat>> {
    rows.iter()
        .enumerate()
        .map(|(i, a)| {
            let n = (a[0].abs().max(a[1].abs()).max(a[2].abs()), norm3(a));
            if !a.iter().all(|v| v.is_finite()) {
                Err(crate::Error::value(format!(
                    "acc row {i} is not finite: {a:?}"
                )))
            } else if n.0 > MAX_SPECIFIC_FORCE_M_S2 {
                Err(crate::Error::value(format!(
                    "acc row {i} is {a:?} m/s²; no accelerometer reads more than \
                     {MAX_SPECIFIC_FORCE_M_S2} m/s² (check the units: m/s², not counts)"
                )))
            } else if n.1 < MIN_SPECIFIC_FORCE_M_S2 {
                Err(crate::Error::value(format!(
                    "acc row {i} is {a:?} m/s²: too small to give a direction for gravity"
                )))
            } else {
                Ok(from_gravity(a))
            }
        })
        .collect()
}

fn norm3(a: &Vec3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Hamilton `[w,x,y,z]` to scipy's scalar-last `[x,y,z,w]`.
#[inline]
pub fn to_scalar_last(q: &Quat) -> [f64; 4] {
    [q[1], q[2], q[3], q[0]]
}

#[inline]
pub fn from_scalar_last(q: &[f64; 4]) -> Quat {
    [q[3], q[0], q[1], q[2]]
}

/// ENU↔NED: the frame change is a rotation of π about (1,1,0)/√2; applying it on the left
/// converts a sensor-to-ENU quaternion to sensor-to-NED (and back: it is its own inverse up to sign).
pub fn enu_to_ned(q: &Quat) -> Quat {
    let s = std::f64::consts::FRAC_1_SQRT_2;
    mul(&[0.0, s, s, 0.0], q)
}

pub fn ned_to_enu(q: &Quat) -> Quat {
    let s = std::f64::consts::FRAC_1_SQRT_2;
    mul(&[0.0, -s, -s, 0.0], q)
}

/// Inclination (tilt) angle between the earth z axis and the sensor's z axis mapped to earth, rad.
pub fn inclination_of(q: &Quat) -> f64 {
    let z = rotate(q, &[0.0, 0.0, 1.0]);
    z[2].clamp(-1.0, 1.0).acos()
}

#[inline]
pub fn dot(a: &Vec3, b: &Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub fn cross(a: &Vec3, b: &Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
pub fn vnorm(a: &Vec3) -> f64 {
    dot(a, a).sqrt()
}

#[inline]
pub fn vscale(a: &Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[inline]
pub fn vadd(a: &Vec3, b: &Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline]
pub fn vsub(a: &Vec3, b: &Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[cfg(test)]
mod checked_gravity_tests {
    use super::*;

    #[test]
    fn impossible_gravity_is_refused_naming_the_row() {
        assert!(from_gravity_checked(&[[0.0, 0.0, 9.81]]).is_ok());
        for (a, m) in [
            ([f64::NAN, 0.0, 9.8], "not finite"),
            ([f64::INFINITY, 0.0, 0.0], "not finite"),
            ([0.0, 0.0, 0.0], "too small"),
            ([1e300, 0.0, 0.0], "no accelerometer"),
        ] {
            let e = from_gravity_checked(&[[0.0, 0.0, 9.8], a]).unwrap_err();
            assert!(
                e.message.contains("row 1") && e.message.contains(m),
                "{}",
                e.message
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < tol)
    }

    #[test]
    fn rotate_matches_sandwich_product() {
        let q = normalize(&[0.3, -0.5, 0.7, 0.2]);
        let v = [0.4, -1.2, 2.5];
        let p = mul(&mul(&q, &[0.0, v[0], v[1], v[2]]), &conj(&q));
        assert!(close(&rotate(&q, &v), &p[1..], 1e-12));
        assert!(close(&rotate_inv(&q, &rotate(&q, &v)), &v, 1e-12));
    }

    #[test]
    fn quarter_turn_about_z_maps_x_to_y() {
        let q = from_axis_angle(&[0.0, 0.0, 1.0], FRAC_PI_2);
        assert!(close(
            &rotate(&q, &[1.0, 0.0, 0.0]),
            &[0.0, 1.0, 0.0],
            1e-12
        ));
    }

    #[test]
    fn rotvec_round_trip_and_small_angles() {
        for r in [[0.1, -0.2, 0.3], [1e-14, 0.0, 0.0], [3.0, 0.1, -0.2]] {
            let back = to_rotvec(&from_rotvec(&r));
            assert!(close(&back, &r, 1e-10), "{r:?} -> {back:?}");
        }
    }

    #[test]
    fn flat_at_rest_is_identity_and_tilt_is_recovered() {
        let q = from_gravity(&[0.0, 0.0, 9.81]);
        assert!(close(&q, &IDENTITY, 1e-12));
        let q = from_gravity(&[0.0, 0.0, -9.81]);
        assert!((inclination_of(&q) - std::f64::consts::PI).abs() < 1e-9);
        let acc = [0.0, 9.81 * 0.5f64.sin(), 9.81 * 0.5f64.cos()];
        let q = from_gravity(&acc);
        assert!(close(&rotate(&q, &acc), &[0.0, 0.0, 9.81], 1e-9));
    }

    #[test]
    fn ned_round_trip_and_up_becomes_down() {
        let q = normalize(&[0.9, 0.1, -0.3, 0.2]);
        let back = ned_to_enu(&enu_to_ned(&q));
        let same = close(&back, &q, 1e-12) || close(&back, &q.map(|v| -v), 1e-12);
        assert!(same);
        // A vector that is "up" in ENU is "down" (−z) in NED; east (x) becomes y.
        let n = enu_to_ned(&IDENTITY);
        assert!(close(
            &rotate(&n, &[0.0, 0.0, 1.0]),
            &[0.0, 0.0, -1.0],
            1e-12
        ));
        assert!(close(
            &rotate(&n, &[1.0, 0.0, 0.0]),
            &[0.0, 1.0, 0.0],
            1e-12
        ));
    }
}
