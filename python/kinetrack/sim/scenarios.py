"""Motion scenarios with ground truth: `SCENARIOS[name](seed=..., **opts) -> Motion`.

Sensor frame for worn scenarios (lower back): x forward, y left, z up when standing upright.
For the hand-held scenarios the device lies flat on a table: z up.
Every scenario starts at rest for `rest_s` seconds (start-up calibration).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import KinetrackError
from . import gait, keyframes, rotation
from .keyframes import Segment
from .motion import Motion, build, time_grid
from .signals import Sig, smoothstep

DEG = np.pi / 180.0
TABLE_HEIGHT_M = 0.75
TRUNK_HEIGHT_M = 1.0  # lower-back sensor height when standing


def _finish(name, t, track, pos, labels, events, options) -> Motion:
    events = sorted(events, key=lambda e: e["time_s"])
    return build(name, t, track, pos, labels, events, options)


def rest(
    seed: int = 0,
    duration_s: float = 60.0,
    tilt_deg: float = 0.0,
    tilt_axis: tuple[float, float, float] = (1.0, 0.0, 0.0),
    yaw_deg: float = 0.0,
    rate_hz: float = 1000.0,
) -> Motion:
    """The device lying still, optionally tilted by `tilt_deg` about `tilt_axis` (earth frame)."""
    t = time_grid(duration_s, rate_hz)
    q = rotation.qmul(
        rotation.from_axis_angle(np.asarray(tilt_axis, float), tilt_deg * DEG),
        rotation.from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw_deg * DEG),
    )
    track = rotation.constant(len(t), q)
    pos = (Sig.const(t, 0.0), Sig.const(t, 0.0), Sig.const(t, TABLE_HEIGHT_M))
    labels = np.full(len(t), "rest", dtype="<U12")
    opts = dict(duration_s=duration_s, tilt_deg=tilt_deg, tilt_axis=list(tilt_axis), yaw_deg=yaw_deg)
    return _finish("rest", t, track, pos, labels, [], opts)


def four_rotations(
    seed: int = 0,
    rest_s: float = 35.0,
    final_rest_s: float = 10.0,
    rotation_s: float = 1.5,
    pause_s: float = 0.7,
    rate_hz: float = 1000.0,
) -> Motion:
    """Thesis Fig. 6-2/6-3: four hand rotations of roughly 90° that return to the start.

    Default `rest_s` = 35 s covers the thesis's 1000-packet start-up average at ≈30 Hz. The device
    is lifted 0.15 m, rotated about (perturbed) x, y, x axes by ≈ +90°, +90°, −90°, and the fourth
    rotation is exactly the one that brings it back (about ≈ −z, ≈ 90°); then it is set down.
    """
    rng = np.random.default_rng(seed)
    lift_s = 1.0
    t_rot0 = rest_s + lift_s + pause_s
    duration = t_rot0 + 4 * rotation_s + 3 * pause_s + pause_s + lift_s + final_rest_s
    t = time_grid(duration, rate_hz)

    def perturbed(axis):
        a = np.asarray(axis, float) + rng.normal(0.0, 0.08, 3)
        return a / np.linalg.norm(a)

    axes = [perturbed([1, 0, 0]), perturbed([0, 1, 0]), perturbed([1, 0, 0])]
    angles = [90.0 + rng.normal(0, 4), 90.0 + rng.normal(0, 4), -90.0 + rng.normal(0, 4)]
    partial = np.array([1.0, 0.0, 0.0, 0.0])
    for ax, ang in zip(axes, angles):
        partial = rotation.qmul(partial, rotation.from_axis_angle(ax, ang * DEG))
    ax4, ang4 = rotation.to_axis_angle(rotation.qconj(partial))
    axes.append(ax4)
    angles.append(ang4 / DEG)

    yaw0 = rng.uniform(-180, 180)
    track = rotation.constant(len(t), rotation.from_axis_angle(np.array([0, 0, 1.0]), yaw0 * DEG))
    events: list[dict[str, Any]] = []
    for k, (ax, ang) in enumerate(zip(axes, angles)):
        ts = t_rot0 + k * (rotation_s + pause_s)
        angle = smoothstep(t, ts, rotation_s) * (ang * DEG)
        track = rotation.compose(track, rotation.fixed_axis(ax, angle))
        events.append(
            {
                "type": "rotation",
                "time_s": ts,
                "duration_s": rotation_s,
                "axis_sensor": [float(a) for a in ax],
                "angle_deg": float(ang),
            }
        )

    t_down = t_rot0 + 4 * rotation_s + 3 * pause_s + pause_s
    lift = smoothstep(t, rest_s, lift_s) - smoothstep(t, t_down, lift_s)
    z = TABLE_HEIGHT_M + 0.15 * lift
    drift = rng.normal(0, 0.02, 2)  # the hand wanders a little while held
    x = lift * drift[0] + lift * 0.01 * (smoothstep(t, t_rot0, 4 * rotation_s) * 6.0).sin()
    y = lift * drift[1]
    labels = np.full(len(t), "rest", dtype="<U12")
    labels[(t >= rest_s) & (t < t_down + lift_s)] = "handheld"
    events += [{"type": "lift", "time_s": rest_s}, {"type": "set_down", "time_s": t_down + lift_s}]
    opts = dict(rest_s=rest_s, final_rest_s=final_rest_s, rotation_s=rotation_s, pause_s=pause_s)
    return _finish("four-rotations", t, track, (x, y, z), labels, events, opts)


def _turns(rng, start_s, walk_s, n_turns, dur, step_s=1.1):
    """Evenly spaced turns, as many of `n_turns` as fit with a step of straight walking between."""
    while n_turns > 0 and walk_s / (n_turns + 1) < dur + step_s:
        n_turns -= 1
    if n_turns <= 0:
        return []
    times = start_s + walk_s * (np.arange(1, n_turns + 1) / (n_turns + 1))
    return [(float(ts - dur / 2), float(rng.choice([-90.0, 90.0, 180.0]))) for ts in times]


def walking(
    seed: int = 0,
    rest_s: float = 5.0,
    walk_s: float = 60.0,
    stand_s: float = 5.0,
    n_turns: int = 3,
    step_period_s: float = 1.1,
    speed_m_s: float = 0.6,
    rate_hz: float = 1000.0,
) -> Motion:
    """Lower-back sensor (Fig. 6-1): stand still, walk with a few turns, stand still."""
    rng = np.random.default_rng(seed)
    n_steps = max(2, int(round(walk_s / step_period_s)))
    walk_s = n_steps * step_period_s
    t = time_grid(rest_s + walk_s + stand_s, rate_hz)
    p = gait.GaitParams(step_period_s=step_period_s, speed_m_s=speed_m_s, phases_rad=tuple(rng.uniform(-0.3, 0.3, 3)))
    heading0 = rng.uniform(-np.pi, np.pi)
    w = gait.walk(
        t, rest_s, n_steps, heading0, _turns(rng, rest_s, walk_s, n_turns, p.turn_duration_s, step_period_s), p
    )
    track = rotation.euler_zyx(t, w.yaw, w.pitch, w.roll)
    pos = (w.x, w.y, w.z + TRUNK_HEIGHT_M)
    labels = np.full(len(t), "standing", dtype="<U12")
    labels[(t >= rest_s) & (t < rest_s + walk_s)] = "walking"
    opts = dict(
        rest_s=rest_s, walk_s=walk_s, stand_s=stand_s, n_turns=n_turns, step_period_s=step_period_s, speed_m_s=speed_m_s
    )
    return _finish("walking", t, track, pos, labels, w.events, opts)


# Trunk (lower-back sensor) postures: angles in degrees, height in metres.
STANDING = dict(pitch=2.0, roll=0.0, twist=0.0, z=TRUNK_HEIGHT_M)
SITTING = dict(pitch=-20.0, roll=0.0, twist=0.0, z=0.55)  # pelvis tilts back on a chair
SUPINE = dict(pitch=-85.0, roll=0.0, twist=0.0, z=0.55)  # on a bed, head slightly raised
LEFT_SIDE = dict(pitch=-88.0, roll=0.0, twist=90.0, z=0.6)  # turned about the body's long axis


def sit_stand_lie(
    seed: int = 0,
    rest_s: float = 5.0,
    hold_s: float = 15.0,
    rate_hz: float = 1000.0,
) -> Motion:
    """Stand → sit → lie supine → lie on the left side → supine → sit → stand.

    Transitions go through intermediate poses (the trunk flexes forward to stand up or sit down,
    the pelvis moves back onto the chair). `twist` is a rotation about the body's long axis (z).
    """
    rng = np.random.default_rng(seed)
    hold = lambda: float(hold_s * rng.uniform(0.8, 1.2))  # noqa: E731
    seat_x = -0.25  # the chair is behind the standing position
    segs = [
        Segment(rest_s, "standing", {}),
        Segment(hold(), "standing", {}),
        Segment(1.2, "transition", dict(pitch=35.0, z=0.8, x=-0.1)),
        Segment(1.0, "transition", dict(SITTING, x=seat_x)),
        Segment(hold(), "sitting", {}),
        Segment(2.5, "transition", dict(SUPINE, x=seat_x - 0.3)),
        Segment(hold(), "lying", {}),
        Segment(2.0, "transition", dict(LEFT_SIDE)),
        Segment(hold(), "lying", {}),
        Segment(2.0, "transition", dict(SUPINE)),
        Segment(hold(), "lying", {}),
        Segment(2.5, "transition", dict(SITTING, x=seat_x)),
        Segment(hold(), "sitting", {}),
        Segment(1.0, "transition", dict(pitch=35.0, z=0.8, x=-0.1)),
        Segment(1.2, "transition", dict(STANDING, x=0.0)),
        Segment(hold(), "standing", {}),
    ]
    duration = sum(s.duration_s for s in segs)
    t = time_grid(duration, rate_hz)
    yaw0 = float(rng.uniform(-180, 180))
    start = dict(STANDING, yaw=yaw0)
    ch, labels, spans = keyframes.run(t, start, segs)
    # the seat offset is along the facing direction
    c, s = np.cos(yaw0 * DEG), np.sin(yaw0 * DEG)
    x = ch["x"] * c - ch["y"] * s
    y = ch["x"] * s + ch["y"] * c
    track = rotation.compose(
        rotation.euler_zyx(t, ch["yaw"], ch["pitch"], ch["roll"]),
        rotation.fixed_axis(np.array([0.0, 0.0, 1.0]), ch["twist"]),
    )
    events = []
    prev = None
    for t0, t1, lab in spans:
        if lab != prev:
            events.append({"type": "posture", "time_s": t0, "label": lab})
        prev = lab
    opts = dict(rest_s=rest_s, hold_s=hold_s)
    return _finish("sit-stand-lie", t, track, (x, y, ch["z"]), labels, events, opts)


def fall(
    seed: int = 0,
    rest_s: float = 5.0,
    walk_s: float = 10.0,
    lie_s: float = 20.0,
    direction: str = "forward",
    drop_s: float = 0.55,
    impact_s: float = 0.1,
    rate_hz: float = 1000.0,
) -> Motion:
    """Walk, then fall (`forward`, `sideways` to the right, or `backward`), then lie still.

    The trunk drops with a near-free-fall descent over `drop_s` and stops within `impact_s`;
    peak specific force ≈ g + 1.875·v/impact_s (≈ 6 g at the defaults, above 3 g), and the trunk
    turns by ≈ 85–90° within `drop_s + impact_s` (≈ 240 °/s, above the thesis gyro's range).
    """
    if direction not in ("forward", "sideways", "backward"):
        raise KinetrackError(f"fall direction must be forward, sideways or backward, got {direction!r}")
    rng = np.random.default_rng(seed)
    p = gait.GaitParams(phases_rad=tuple(rng.uniform(-0.3, 0.3, 3)))
    T = p.step_period_s
    n_steps = max(3, int(round(walk_s / T)))
    t_fall = rest_s + (n_steps - 0.3) * T  # mid-stride, after toe-off
    fall_s = drop_s + impact_s
    t_still = t_fall + fall_s
    t = time_grid(t_still + lie_s, rate_hz)
    heading0 = rng.uniform(-np.pi, np.pi)
    w = gait.walk(t, rest_s, n_steps + 2, heading0, [], p, stop="abrupt", stop_s=t_fall, stop_duration_s=fall_s)

    final_z = {"forward": 0.12, "sideways": 0.15, "backward": 0.1}[direction]
    drop_m = TRUNK_HEIGHT_M - final_z
    v_peak = 2.0 * drop_m / fall_s  # ∫ of the velocity bump = v_peak·(drop_s + impact_s)/2
    vz = -v_peak * (smoothstep(t, t_fall, drop_s) - smoothstep(t, t_fall + drop_s, impact_s))
    z = vz.integral(t) + TRUNK_HEIGHT_M + w.z
    turn = smoothstep(t, t_fall, fall_s)
    tilt = {"forward": (88.0, 0.0), "sideways": (0.0, 88.0), "backward": (-88.0, 0.0)}[direction]
    pitch = w.pitch + turn * (tilt[0] * DEG)
    roll = w.roll + turn * (tilt[1] * DEG)
    # the trunk travels ~0.5 m in the fall direction (in the walking frame: forward or right)
    slide = turn * 0.5
    h0c, h0s = np.cos(heading0), np.sin(heading0)
    fwd, side = {"forward": (1.0, 0.0), "sideways": (0.0, -1.0), "backward": (-0.6, 0.0)}[direction]
    x = w.x + slide * (fwd * h0c - side * h0s)
    y = w.y + slide * (fwd * h0s + side * h0c)
    track = rotation.euler_zyx(t, w.yaw, pitch, roll)
    labels = np.full(len(t), "standing", dtype="<U12")
    labels[(t >= rest_s) & (t < t_fall)] = "walking"
    labels[(t >= t_fall) & (t < t_still)] = "falling"
    labels[t >= t_still] = "lying"
    t_impact = t_fall + drop_s + 0.5 * impact_s
    events = [e for e in w.events if e["time_s"] < t_fall]
    events += [
        {"type": "fall_start", "time_s": t_fall, "direction": direction},
        {"type": "impact", "time_s": t_impact},
        {"type": "lying_start", "time_s": t_still},
    ]
    opts = dict(rest_s=rest_s, walk_s=walk_s, lie_s=lie_s, direction=direction, drop_s=drop_s, impact_s=impact_s)
    m = _finish("fall", t, track, (x, y, z), labels, events, opts)
    win = (t > t_fall) & (t < t_still)
    peak = np.linalg.norm(m.acc_m_s2[win], axis=1)
    for e in m.events:
        if e["type"] == "impact":
            e["peak_acc_m_s2"] = float(peak.max())
            e["peak_time_s"] = float(t[win][peak.argmax()])
    return m


def patient_day(
    seed: int = 0,
    day_fraction: float = 0.01,
    fall: bool = True,
    rate_hz: float = 200.0,
) -> Motion:
    """A simulated patient's day (`sim.patient`): night lying supine and on the side, sitting,
    standing, walks, a forward fall in the afternoon followed by a long lie on the floor,
    getting up — compressed by `day_fraction` (0.01: 24 h in 14.4 min, postures proportionally
    shorter, walks by √fraction), so the emulator can stream it in a couple of minutes."""
    from .patient import patient_motion, plan_days

    if not 0.0 < day_fraction <= 1.0:
        raise KinetrackError(f"day_fraction must be in (0, 1], got {day_fraction}")
    plan = plan_days(1, seed=seed, fall_day=0 if fall else None, day_fraction=day_fraction)[0]
    m = patient_motion(plan, rate_hz=rate_hz, seed=seed)
    m.name = "patient-day"
    m.options.update(day_fraction=day_fraction, fall=fall)
    return m


SCENARIOS: dict[str, Callable[..., Motion]] = {
    "rest": rest,
    "four-rotations": four_rotations,
    "walking": walking,
    "sit-stand-lie": sit_stand_lie,
    "fall": fall,
    "foot": __import__("kinetrack.sim.foot", fromlist=["foot"]).foot,  # foot-mounted walk/run (sim/foot.py)
    "patient-day": patient_day,
}


def scenario(name: str, seed: int = 0, **opts: Any) -> Motion:
    """Build scenario `name` (see `SCENARIOS`); options are the scenario function's keywords."""
    try:
        fn = SCENARIOS[name]
    except KeyError:
        raise KinetrackError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}") from None
    try:
        return fn(seed=seed, **opts)
    except TypeError as exc:
        raise KinetrackError(f"scenario {name!r}: {exc}") from None
