"""Ground-truth motion: what the sensor really did, on a fine time grid."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..constants import GRAVITY_M_S2
from .rotation import Track, rotate_inv
from .signals import Sig

# Per-sample labels (numpy str array). Posture/activity of the wearer, or what the hand does.
LABELS = (
    "rest",  # device lying still, not worn (rest, four-rotations before/after)
    "handheld",  # device moved by hand (four-rotations)
    "standing",
    "walking",
    "transition",  # posture change between standing / sitting / lying
    "sitting",
    "lying",
    "falling",  # from loss of balance to the end of the impact
)


@dataclass
class Motion:
    """Sensor trajectory sampled at `rate_hz` with mutually consistent truth.

    - `time_s` (N,): uniform grid from 0.
    - `quat` (N,4): sensor→ENU, Hamilton scalar-first.
    - `gyr_rad_s` (N,3): true body angular rate (sensor frame).
    - `acc_m_s2` (N,3): true specific force in the sensor frame, Rᵀ(a_earth + [0, 0, g]).
    - `acc_earth_m_s2`, `vel_m_s`, `pos_m` (N,3): kinematic acceleration, velocity, position (ENU).
    - `labels` (N,): strings from `LABELS`.
    - `events`: dicts with at least `type` and `time_s` (e.g. `step`, `impact`).
    """

    name: str
    time_s: np.ndarray
    quat: np.ndarray
    gyr_rad_s: np.ndarray
    acc_m_s2: np.ndarray
    acc_earth_m_s2: np.ndarray
    vel_m_s: np.ndarray
    pos_m: np.ndarray
    labels: np.ndarray
    events: list[dict[str, Any]] = field(default_factory=list)
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def rate_hz(self) -> float:
        return float(1.0 / (self.time_s[1] - self.time_s[0]))

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1])

    def __len__(self) -> int:
        return len(self.time_s)


def time_grid(duration_s: float, rate_hz: float) -> np.ndarray:
    if not duration_s > 0:
        raise ValueError(f"duration_s must be > 0, got {duration_s}")
    if not rate_hz >= 100:
        raise ValueError(f"rate_hz must be >= 100 (truth is interpolated from it), got {rate_hz}")
    n = int(round(duration_s * rate_hz)) + 1
    return np.arange(n) / rate_hz


def build(
    name: str,
    t: np.ndarray,
    track: Track,
    position: tuple[Sig, Sig, Sig],
    labels: np.ndarray,
    events: list[dict[str, Any]],
    options: dict[str, Any],
) -> Motion:
    """Assemble a Motion from an orientation track and a position given as three C² signals."""
    quat, gyr = track
    pos = np.stack([p.v for p in position], axis=-1)
    vel = np.stack([p.d1 for p in position], axis=-1)
    acc_e = np.stack([p.d2 for p in position], axis=-1)
    specific_force = rotate_inv(quat, acc_e + np.array([0.0, 0.0, GRAVITY_M_S2]))
    return Motion(
        name=name,
        time_s=t,
        quat=quat,
        gyr_rad_s=gyr,
        acc_m_s2=specific_force,
        acc_earth_m_s2=acc_e,
        vel_m_s=vel,
        pos_m=pos,
        labels=np.asarray(labels),
        events=events,
        options=options,
    )


def sample(m: Motion, times_s: np.ndarray) -> dict[str, np.ndarray]:
    """Truth at arbitrary instants inside the grid: linear interpolation (quaternions normalised;
    the grid is fine enough that this is far below any sensor's noise), labels of the preceding
    grid sample."""
    times_s = np.asarray(times_s, float)
    if times_s.size and (times_s.min() < m.time_s[0] or times_s.max() > m.time_s[-1]):
        raise ValueError("sample times outside the motion's time span")
    pos = np.clip((times_s - m.time_s[0]) * m.rate_hz, 0.0, len(m) - 1.0)
    i0 = np.minimum(np.floor(pos).astype(np.int64), len(m) - 2)
    f = (pos - i0)[..., None]

    def lerp(x):
        return x[i0] * (1.0 - f) + x[i0 + 1] * f

    q = lerp(m.quat)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return {
        "quat": q,
        "gyr_rad_s": lerp(m.gyr_rad_s),
        "acc_m_s2": lerp(m.acc_m_s2),
        "acc_earth_m_s2": lerp(m.acc_earth_m_s2),
        "vel_m_s": lerp(m.vel_m_s),
        "pos_m": lerp(m.pos_m),
        "labels": m.labels[np.minimum(np.floor(pos + 1e-9).astype(np.int64), len(m) - 1)],
    }
