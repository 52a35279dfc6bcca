"""Foot-mounted walking and running with ground truth: `foot(seed=..., gait="walk"|"run", ...)`.

Sensor on the instep, frame x forward, y left, z up when the foot is flat. Each stride: the foot
is flat and still during stance (the truth of zero velocity), then in swing it lifts, pitches
toe-up and back, and moves one stride forward along the current heading; turning strides also
change the heading during swing. All signals are C² smoothsteps (`kinetrack.sim.signals`), so
specific force and angular rate are exact derivatives of the true trajectory. `stance` in the
returned Motion's `options["stance_intervals_s"]` lists the truly still intervals; `events`
hold each stride (`type="stride"`, start/end at mid-stance, `length_m`).
"""

from __future__ import annotations

import numpy as np

from ..errors import KinetrackError
from . import rotation
from .motion import Motion, build, time_grid
from .signals import Sig, ramp_sequence

DEG = np.pi / 180.0
GAITS = {
    # stride time s, stance fraction, stride length m, lift m, peak pitch rad
    "walk": (1.1, 0.6, 1.4, 0.12, 35 * DEG),
    "run": (0.72, 0.35, 2.6, 0.25, 60 * DEG),
}


def foot(
    seed: int = 0,
    gait: str = "walk",
    strides: int = 8,
    rest_s: float = 2.0,
    final_rest_s: float = 1.0,
    turn_every: int = 4,
    turn_deg: float = 180.0,
    rate_hz: float = 8000.0,
) -> Motion:
    """`rate_hz` is the truth grid: a foot's angular rate changes fast (60° of pitch in a quarter
    of a second when running), so the default 8 kHz keeps the sampled truth consistent to 1e-5 rad
    (gyro integrated against the true orientation); sample it at a sensor's rate with
    `kinetrack.sim.sample`, or build at the sensor's rate directly (≥ 100 Hz)."""
    if gait not in GAITS:
        raise KinetrackError(f"unknown gait {gait!r}; known: {', '.join(GAITS)}")
    rng = np.random.default_rng(seed)
    stride_s, stance_frac, length_m, lift_m, pitch_rad = GAITS[gait]
    duration = rest_s + strides * stride_s + final_rest_s
    t = time_grid(duration, rate_hz)
    heading = heading0 = rng.uniform(-np.pi, np.pi)
    x = y = 0.0
    mx, my, mz, mp, myaw = [], [], [], [], []
    events, stance = [], []
    t_prev_mid, prev_xy = None, np.zeros(2)
    for i in range(strides):
        ts = rest_s + i * stride_s  # swing start (the rest / previous stance ends here)
        sw = stride_s * (1.0 - stance_frac)
        length = length_m * (1.0 + 0.05 * rng.standard_normal())
        turning = turn_every > 0 and (i + 1) % turn_every == 0 and i + 1 < strides
        new_heading = heading + (turn_deg * DEG if turning else 0.0)
        # A turning stride is a short pivot step.
        if turning:
            length *= 0.3
        x, y = x + length * np.cos(heading), y + length * np.sin(heading)
        mx.append((ts, sw, x))
        my.append((ts, sw, y))
        mz += [(ts, sw / 2, lift_m), (ts + sw / 2, sw / 2, 0.0)]
        mp += [(ts, sw / 2, -pitch_rad), (ts + sw / 2, sw / 2, 0.0)]
        myaw.append((ts, sw, new_heading)) if turning else None
        mid = ts + sw + 0.5 * stride_s * stance_frac
        stance.append((ts - stride_s * stance_frac, ts) if i else (0.0, ts))
        if t_prev_mid is not None:
            events.append(
                {
                    "type": "stride",
                    "time_s": t_prev_mid,
                    "end_s": mid,
                    "length_m": float(np.hypot(*(np.array([x, y]) - prev_xy))),
                }
            )
        t_prev_mid, prev_xy = mid, np.array([x, y])
        heading = new_heading
    stance.append((rest_s + strides * stride_s, duration))
    px = ramp_sequence(t, 0.0, mx)
    py = ramp_sequence(t, 0.0, my)
    pz = ramp_sequence(t, 0.0, mz)
    yaw = ramp_sequence(t, heading0, myaw)
    pitch = ramp_sequence(t, 0.0, mp)
    track = rotation.euler_zyx(t, yaw, pitch, Sig.const(t, 0.0))
    moving = np.zeros(len(t), dtype=bool)
    for t0, dur, _ in mx:
        moving |= (t > t0) & (t < t0 + dur)
    labels = np.where(moving, "walking", "standing")
    options = {
        "gait": gait,
        "strides": strides,
        "rest_s": rest_s,
        "stride_s": stride_s,
        "stance_fraction": stance_frac,
        "stance_intervals_s": [(float(a), float(b)) for a, b in stance],
        "rate_hz": rate_hz,
    }
    return build(f"foot-{gait}", t, track, (px, py, pz), labels, events, options)


def stance_truth(m: Motion) -> np.ndarray:
    """Per-sample truth of zero velocity (the foot flat and still)."""
    return np.linalg.norm(m.vel_m_s, axis=1) < 1e-9
