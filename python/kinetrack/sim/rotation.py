"""Orientation tracks: a quaternion trajectory with its exact body angular rate.

A track is `(quat (N,4), gyr_rad_s (N,3))`: Hamilton scalar-first sensor→earth quaternions and
the angular rate expressed in the sensor frame, ω = 2·q* ⊗ q̇. Tracks compose exactly:
for q = a ⊗ b the body rate is R(b)ᵀ ω_a + ω_b. The vectorised products below are the
simulator's private numpy helpers (the core's quaternion code works on single samples);
tests check them against `kinetrack._core.quat_rotate`.
"""

from __future__ import annotations

import numpy as np

from .signals import Sig

Track = tuple[np.ndarray, np.ndarray]


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(np.asarray(a, float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def qconj(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, float) * np.array([1.0, -1.0, -1.0, -1.0])


def rotmat(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) matrices R with v_earth = R v_sensor."""
    w, x, y, z = np.moveaxis(np.asarray(q, float), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Sensor → earth: q ⊗ v ⊗ q*."""
    return np.einsum("...ij,...j->...i", rotmat(q), v)


def rotate_inv(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Earth → sensor: q* ⊗ v ⊗ q."""
    return np.einsum("...ji,...j->...i", rotmat(q), v)


def from_axis_angle(axis: np.ndarray, angle_rad: np.ndarray | float) -> np.ndarray:
    axis = np.asarray(axis, float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * np.asarray(angle_rad, float)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def to_axis_angle(q: np.ndarray) -> tuple[np.ndarray, float]:
    q = np.asarray(q, float)
    q = q if q[0] >= 0 else -q
    s = np.linalg.norm(q[1:])
    angle = 2.0 * np.arctan2(s, q[0])
    axis = q[1:] / s if s > 1e-15 else np.array([1.0, 0.0, 0.0])
    return axis, float(angle)


def constant(n: int, q: np.ndarray | None = None) -> Track:
    q = np.array([1.0, 0.0, 0.0, 0.0]) if q is None else np.asarray(q, float)
    return np.tile(q / np.linalg.norm(q), (n, 1)), np.zeros((n, 3))


def fixed_axis(axis: np.ndarray, angle: Sig) -> Track:
    """Rotation by angle(t) about a fixed axis (the same in both frames of the rotation)."""
    axis = np.asarray(axis, float)
    axis = axis / np.linalg.norm(axis)
    return from_axis_angle(axis, angle.v), angle.d1[:, None] * axis


def compose(a: Track, b: Track) -> Track:
    """q = a ⊗ b (b applied first, in a's rotated frame): ω = R(b)ᵀ ω_a + ω_b."""
    qa, wa = a
    qb, wb = b
    return qmul(qa, qb), rotate_inv(qb, wa) + wb


def euler_zyx(t: np.ndarray, yaw: Sig, pitch: Sig, roll: Sig) -> Track:
    """q = Rz(yaw) ⊗ Ry(pitch) ⊗ Rx(roll) (intrinsic z-y'-x'').

    With the sensor x axis forward, y left and z up, positive pitch tilts x downward (leaning
    forward) and positive roll lifts y and tilts z toward −y (leaning right). The body rate has no singularity (only the
    inverse map does), so ±90° pitch (lying) is fine.
    """
    ez, ey, ex = np.eye(3)[2], np.eye(3)[1], np.eye(3)[0]
    return compose(compose(fixed_axis(ez, yaw), fixed_axis(ey, pitch)), fixed_axis(ex, roll))
