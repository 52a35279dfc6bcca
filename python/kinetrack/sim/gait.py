"""Trunk (lower-back) motion during walking, as C² signals.

A deliberately simple, documented model (see docs/simulator.md): the gait phase advances
steadily; vertical, forward-speed, lateral and angular oscillations at the step or stride
frequency are faded in and out by a smooth envelope; the path heading changes by smooth turns.
Heel strikes are at phase 0 (mod 2π) of the step oscillation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .signals import Sig, linear_phase, ramp_sequence, smoothstep

DEG = np.pi / 180.0


@dataclass(frozen=True)
class GaitParams:
    step_period_s: float = 1.1  # thesis Fig. 6-1: a slow, deliberate walk
    speed_m_s: float = 0.6
    vertical_m: float = 0.025  # CoM vertical oscillation amplitude, step frequency
    vertical_h2_m: float = 0.005  # second harmonic: sharp peaks of vertical acceleration at heel strike
    speed_swing_m_s: float = 0.08  # forward-speed oscillation, step frequency
    lateral_m: float = 0.02  # side-to-side sway, stride frequency
    lean_deg: float = 3.0  # forward trunk lean while walking
    pitch_deg: float = 1.5  # pitch oscillation, step frequency
    roll_deg: float = 2.5  # roll sway, stride frequency
    yaw_deg: float = 3.0  # pelvis/trunk yaw sway, stride frequency
    turn_duration_s: float = 2.5
    phases_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)  # seeded offsets of the sways


@dataclass
class Walk:
    """Channel signals of a walking bout (angles in rad) and its events."""

    yaw: Sig
    pitch: Sig
    roll: Sig
    x: Sig
    y: Sig
    z: Sig
    envelope: Sig
    events: list[dict] = field(default_factory=list)


def walk(
    t: np.ndarray,
    start_s: float,
    n_steps: int,
    heading0_rad: float,
    turns: list[tuple[float, float]],
    p: GaitParams,
    stop: str = "smooth",
    stop_s: float | None = None,
    stop_duration_s: float | None = None,
) -> Walk:
    """Walk from rest at `start_s` for `n_steps` steps.

    `turns` are (start_time_s, angle_deg) changes of the path heading. With `stop="smooth"` the
    gait fades out over the last step; with `stop="abrupt"` it fades out over
    [`stop_s`, `stop_s + stop_duration_s`] (a fall interrupts it).
    """
    T = p.step_period_s
    end_s = start_s + n_steps * T
    up = smoothstep(t, start_s, T)
    if stop == "smooth":
        env = up - smoothstep(t, end_s - T, T)
    else:
        assert stop_s is not None and stop_duration_s is not None
        env = up - smoothstep(t, stop_s, stop_duration_s)
        end_s = stop_s
    w = 2.0 * np.pi / T
    phase = linear_phase(t, start_s + 0.5 * T, w)  # heel strikes at start_s + (k + ½)T
    half = phase * 0.5
    a, b, c = p.phases_rad

    heading = ramp_sequence(
        t,
        heading0_rad,
        _turn_moves(heading0_rad, turns, p.turn_duration_s),
    )
    # vertical: lowest at heel strike; the 2nd harmonic sharpens the upward acceleration peak
    z = env * (-p.vertical_m * phase.cos() - p.vertical_h2_m * (phase * 2.0).cos())
    speed = env * (p.speed_m_s - p.speed_swing_m_s * phase.sin())
    lateral = env * (p.lateral_m * (half + a).sin())
    cos_h, sin_h = heading.cos(), heading.sin()
    x = (speed * cos_h).integral(t) - lateral * sin_h
    y = (speed * sin_h).integral(t) + lateral * cos_h
    pitch = env * (p.lean_deg * DEG + p.pitch_deg * DEG * phase.cos())
    roll = env * (p.roll_deg * DEG * (half + b).sin())
    yaw = heading + env * (p.yaw_deg * DEG * (half + c).sin())

    events = []
    for k in range(n_steps):
        ts = start_s + (k + 0.5) * T
        if ts > end_s:
            break
        events.append({"type": "step", "time_s": ts, "index": k, "foot": "left" if k % 2 else "right"})
    for ts, angle in turns:
        events.append({"type": "turn", "time_s": ts, "duration_s": p.turn_duration_s, "angle_deg": angle})
    return Walk(yaw, pitch, roll, x, y, z, env, events)


def _turn_moves(heading0: float, turns: list[tuple[float, float]], dur: float):
    level = heading0
    moves = []
    for ts, angle_deg in sorted(turns):
        level += angle_deg * DEG
        moves.append((ts, dur, level))
    return moves
