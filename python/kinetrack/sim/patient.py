"""A multi-day patient at home for the analysis layer: nights lying (supine and on the side),
days of sitting, standing at the sink, walks, stairs-like fast walks, optional non-wear and a
fall, with ground truth per sample (posture / activity label), per step (initial contacts) and
per event. Days are planned first (`plan_days`: one `DayPlan` per day, where a slow decline of
walking speed and cadence can be injected) and rendered to samples only when needed
(`render_day`), so a multi-week baseline study can work on the plans' daily truth.

The trunk model is the one of `sim.gait` reduced to what the analyses see: a lower-back sensor
(z up when standing) tilted by the posture; walking adds a vertical specific-force oscillation
at the step frequency with a sharp peak at each heel strike (a second harmonic), a forward
oscillation and pelvis rotation rates. Noise as a modern IMU; `thesis_device.reduce` gives the
thesis hardware's view."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..constants import DEFAULT_SENSOR_HEIGHT_M, GRAVITY_M_S2

G = GRAVITY_M_S2  # kinetrack.constants
DAY_S = 86400.0
POSTURE_PITCH_DEG = {
    "lying": -85.0,
    "lying_side": -88.0,
    "sitting": -20.0,
    "standing": 2.0,
    "walking": 5.0,
    "nonwear": 90.0,
}
LABELS = ("lying", "sitting", "standing", "walking", "nonwear", "fall")


@dataclass
class Segment:
    start_s: float  # from midnight of the day
    duration_s: float
    kind: str  # lying, lying_side, sitting, standing, walking, nonwear, fall
    cadence_spm: float = 0.0
    speed_m_s: float = 0.0


@dataclass
class DayPlan:
    day: int
    segments: list[Segment] = field(default_factory=list)
    cadence_spm: float = 100.0
    speed_m_s: float = 1.0

    def truth(self) -> dict[str, float]:
        """Daily truth the analyses should recover."""
        dur = lambda *k: sum(s.duration_s for s in self.segments if s.kind in k)  # noqa: E731
        walks = [s for s in self.segments if s.kind == "walking"]
        steps = sum(int(s.duration_s * s.cadence_spm / 60.0) + 1 for s in walks)
        return {
            "day": self.day,
            "steps": steps,
            "walking_min": dur("walking") / 60.0,
            "lying_h": dur("lying", "lying_side") / 3600.0,
            "sitting_h": dur("sitting") / 3600.0,
            "standing_h": dur("standing") / 3600.0,
            "nonwear_h": dur("nonwear") / 3600.0,
            "cadence_spm": self.cadence_spm,
            "gait_speed_m_s": self.speed_m_s,
            "falls": sum(1 for s in self.segments if s.kind == "fall"),
            # The night ending this morning (lying, then on the side, from midnight) and the
            # one starting this evening (the day's last segment), seconds after midnight.
            "wake_s": _wake_s(self.segments),
            "bedtime_s": self.segments[-1].start_s if self.segments[-1].kind == "lying" else float("nan"),
        }


def _wake_s(segments: list[Segment]) -> float:
    t = 0.0
    for s in segments:
        if s.kind not in ("lying", "lying_side"):
            return t
        t = s.start_s + s.duration_s
    return t


def plan_days(
    n_days: int,
    seed: int = 0,
    decline_start_day: int | None = None,
    decline_per_day: float = 0.01,
    fall_day: int | None = None,
    nonwear_day: int | None = None,
    day_fraction: float = 1.0,
) -> list[DayPlan]:
    """Daily plans. From `decline_start_day`, cadence and walking speed fall by
    `decline_per_day` (relative) per day and walks get fewer. `day_fraction` < 1 compresses the
    day (same structure, shorter segments) for fast tests."""
    rng = np.random.default_rng(seed)
    plans = []
    for d in range(n_days):
        decline = 1.0
        if decline_start_day is not None and d >= decline_start_day:
            decline = max(0.5, 1.0 - decline_per_day * (d - decline_start_day + 1))
        cadence = 105.0 * decline * (1 + 0.02 * rng.standard_normal())
        speed = 1.05 * decline * (1 + 0.03 * rng.standard_normal())
        f = day_fraction
        segs: list[Segment] = []
        t = 0.0

        def add(kind: str, dur: float, **kw) -> None:
            nonlocal t
            segs.append(Segment(t, dur, kind, **kw))
            t += dur

        # Night: lying 7 h ± 30 min, with a turn onto the side.
        night = (7.0 + 0.5 * rng.standard_normal()) * 3600.0 * f
        add("lying", 0.5 * night)
        add("lying_side", 0.5 * night)
        n_walks = max(2, int(round(12 * decline + rng.normal(0, 1.5))))
        waking_end = DAY_S * f - 1.0 * 3600.0 * f
        while t < waking_end:
            r = rng.uniform()
            if r < 0.35 and n_walks > 0:
                # ≥ 5 s, so a compressed day still has room to stand up before walking off
                add("standing", max(float(rng.uniform(20, 60)) * f**0.5, 5.0))
                add("walking", float(rng.uniform(60, 600)) * f**0.5, cadence_spm=cadence, speed_m_s=speed)
                n_walks -= 1
            elif r < 0.8:
                add("sitting", float(rng.uniform(600, 3600)) * f)
            else:
                add("standing", max(float(rng.uniform(60, 900)) * f, 5.0))
            if d == nonwear_day and 12 * 3600 * f < t < 13 * 3600 * f:
                add("nonwear", 2.0 * 3600.0 * f)
            if d == fall_day and 15 * 3600 * f < t and not any(s.kind == "fall" for s in segs):
                add("walking", 30.0, cadence_spm=cadence, speed_m_s=speed)
                add("fall", 1.0)
                add("lying", 20.0 * 60.0 * f**0.5)  # a long lie on the floor
        add("lying", max(DAY_S * f - t, 1.0))
        for s in segs:
            if s.start_s + s.duration_s > DAY_S * f:
                s.duration_s = max(DAY_S * f - s.start_s, 0.0)
        plans.append(DayPlan(d, [s for s in segs if s.duration_s > 0], cadence, speed))
    return plans


@dataclass
class DaySamples:
    time_s: np.ndarray  # from the start of the recording (day · day length + time of day)
    acc_m_s2: np.ndarray
    gyr_rad_s: np.ndarray
    quat: np.ndarray  # true sensor→ENU
    labels: np.ndarray  # per sample, one of LABELS
    ic_time_s: np.ndarray  # true heel strikes
    events: list[dict]


def _rot_y(pitch_rad: np.ndarray) -> np.ndarray:
    return np.column_stack(
        [np.cos(pitch_rad / 2), np.zeros_like(pitch_rad), np.sin(pitch_rad / 2), np.zeros_like(pitch_rad)]
    )


# Impact duration of `render_day`'s fall (a half-sine that stops the descent).
RENDER_IMPACT_S = 0.12
# Lower-back height of the simulated walker; its trunk bounces as the step model says (the
# core's pendulum factor, `nav::pdr`), so the analysis reads the planned speed back.
SENSOR_HEIGHT_M = DEFAULT_SENSOR_HEIGHT_M  # the population adult the analysis assumes


def _core_pendulum_k() -> float:
    from .. import _core

    return float(_core.pdr_default_params()["k_factor"])


PENDULUM_K = _core_pendulum_k()


def pendulum_excursion_m(step_m: float, height_m: float = SENSOR_HEIGHT_M, k: float = PENDULUM_K) -> float:
    """Vertical excursion h of the trunk over a step of `step_m`: Zijlstra & Hof's
    step = k · 2√(2 l h − h²) solved for h (a too-long step is capped at h = l)."""
    half = min(step_m / (2.0 * k), height_m)
    return height_m - float(np.sqrt(height_m * height_m - half * half))


def render_day(
    plan: DayPlan,
    rate_hz: float = 100.0,
    seed: int = 0,
    day_length_s: float = DAY_S,
    window_s: tuple[float, float] | None = None,
) -> DaySamples:
    """Samples of one planned day at `rate_hz` (sensor z up when standing). `window_s` renders
    only [from, to) seconds of the day — the same samples as that part of the whole day, so a
    long recording can be produced piece by piece."""
    end = max(s.start_s + s.duration_s for s in plan.segments)
    k0, k1 = 0, int(np.ceil(end * rate_hz))
    if window_s is not None:
        k0 = max(int(np.ceil(window_s[0] * rate_hz - 1e-9)), 0)
        k1 = min(int(np.ceil(window_s[1] * rate_hz - 1e-9)), k1)
    t = np.arange(k0, max(k1, k0)) / rate_hz
    n = len(t)
    pitch = np.zeros(n)
    acc_e = np.zeros((n, 3))  # earth-frame acceleration (without gravity)
    gyr = np.zeros((n, 3))
    labels = np.empty(n, dtype="<U8")
    ics: list[float] = []
    events: list[dict] = []
    for j, s in enumerate(plan.segments):
        a, b = np.searchsorted(t, [s.start_s, s.start_s + s.duration_s])
        if b <= a:
            continue
        rng = np.random.default_rng([seed, plan.day, j])  # per segment: windows render alike
        seg_t = t[a:b] - s.start_s
        label = {"lying_side": "lying"}.get(s.kind, s.kind)
        labels[a:b] = label
        pitch[a:b] = np.deg2rad(POSTURE_PITCH_DEG.get(s.kind, 0.0))
        if s.kind in ("lying", "lying_side", "sitting", "standing"):
            # Breathing, and a fidget (shifting weight, turning in bed) every few minutes:
            # a worn sensor is never still for an hour, which is what non-wear detection uses.
            acc_e[a:b, 2] += 0.05 * np.sin(2 * np.pi * 0.25 * seg_t)
            for t_f in np.cumsum(rng.exponential(240.0, int(s.duration_s / 60.0) + 2)):
                if t_f >= s.duration_s - 2.0:
                    break
                fa, fb = np.searchsorted(seg_t, [t_f, t_f + 2.0])
                if fb <= fa:
                    continue
                acc_e[a + fa : a + fb, :] += (
                    0.6 * np.sin(2 * np.pi * 1.0 * (seg_t[fa:fb] - t_f))[:, None] * rng.uniform(-1, 1, 3)
                )
        if s.kind == "walking":
            f = s.cadence_spm / 60.0
            phase = 2 * np.pi * f * seg_t
            env = np.clip(np.minimum(seg_t, s.duration_s - seg_t) / 1.0, 0.0, 1.0)
            # The trunk's vertical bounce carries the walking speed: its peak-to-peak height per
            # step is the inverted-pendulum excursion of the planned step length (speed / step
            # frequency) at a lower-back height of 0.93 m (Zijlstra & Hof 2003, with the core's
            # factor, `PENDULUM_K`), so a slower walk with the same cadence bounces less.
            a_amp = 0.5 * pendulum_excursion_m(s.speed_m_s / f) * (2 * np.pi * f) ** 2
            acc_e[a:b, 2] += env * a_amp * (np.cos(phase) + 0.5 * np.cos(2 * phase))
            acc_e[a:b, 0] += env * 1.0 * np.sin(phase)
            gyr[a:b, 2] += env * 0.3 * np.sin(phase / 2)
            gyr[a:b, 0] += env * 0.15 * np.sin(phase / 2)
            k = np.arange(int(s.duration_s * f) + 1)
            tk = s.start_s + k / f
            inside = (tk - s.start_s > 1.0) & (s.start_s + s.duration_s - tk > 1.0) & (tk >= t[0]) & (tk <= t[-1])
            ics.extend(tk[inside])
            events.append({"type": "walk", "time_s": s.start_s, "duration_s": s.duration_s})
        if s.kind == "fall":
            # Forward fall: the trunk pitches to horizontal along a smoothstep (peak rate
            # ≈ 170 °/s over 1 s), with reduced support during the descent (|a| ≈ 0.3 g for
            # 0.4 s, building ≈ 2.7 m/s downwards), then an impact that stops it: a half-sine
            # pulse of FALL_IMPACT_S whose impulse equals the descent velocity (≈ 4.7 g peak;
            # SisFall falls stay above 1.5 g for ≈ 0.18 s), 0.35 of it fore-aft.
            u = np.clip(seg_t / max(s.duration_s, 1e-3), 0.0, 1.0)
            sm = u * u * u * (10 - 15 * u + 6 * u * u)
            dsm = 30 * u * u * (1 - u) ** 2 / max(s.duration_s, 1e-3)
            p0, p1 = np.deg2rad(5.0), np.deg2rad(-85.0)
            pitch[a:b] = p0 + (p1 - p0) * sm
            gyr[a:b, 1] += (p1 - p0) * dsm
            nd, ni = int(0.4 * rate_hz), max(int(RENDER_IMPACT_S * rate_hz), 2)
            acc_e[max(b - ni - nd, a) : max(b - ni, a), 2] -= 0.7 * G
            v_down = 0.7 * G * nd / rate_hz
            pulse = np.sin(np.pi * (np.arange(ni) + 0.5) / ni) * (np.pi * v_down / (2 * ni / rate_hz))
            acc_e[max(b - ni, a) : b, 2] += pulse[: b - max(b - ni, a)]
            acc_e[max(b - ni, a) : b, 0] += 0.35 * pulse[: b - max(b - ni, a)]
            events.append({"type": "fall", "time_s": s.start_s + s.duration_s})
        if s.kind == "nonwear":
            events.append({"type": "nonwear", "time_s": s.start_s, "duration_s": s.duration_s})
    q = _rot_y(pitch)
    from .. import _core

    f_earth = acc_e + np.array([0.0, 0.0, G])
    # specific force in the sensor frame: R(q)ᵀ f_earth
    qc = q * np.array([1.0, -1.0, -1.0, -1.0])
    acc = _core.quat_rotate(qc, f_earth)
    rng = np.random.default_rng([seed, plan.day, 10**6, k0])
    worn = labels != "nonwear"
    acc[worn] += rng.normal(0.0, 0.02, (int(worn.sum()), 3))
    acc[~worn] += rng.normal(0.0, 0.002, (int((~worn).sum()), 3))  # still on a table
    gyr += rng.normal(0.0, 0.003, gyr.shape)
    off = plan.day * day_length_s
    return DaySamples(
        t + off,
        acc,
        gyr,
        q,
        labels,
        np.asarray(ics) + off,
        [dict(e, time_s=e["time_s"] + off, day=plan.day) for e in events],
    )


# --- a planned day as a kinematic Motion (for the device simulator and the emulator) ---------

# Trunk poses of the lower-back sensor (degrees, metres), as in `sim.scenarios`.
_POSE = {
    "upright": dict(pitch=2.0, twist=0.0, z=1.0),
    "flexed": dict(pitch=35.0, twist=0.0, z=0.8),  # trunk forward, rising from / lowering to a chair
    "sitting": dict(pitch=-20.0, twist=0.0, z=0.55),
    "lying": dict(pitch=-85.0, twist=0.0, z=0.55),
    "lying_side": dict(pitch=-88.0, twist=90.0, z=0.6),
    "prone": dict(pitch=88.0, twist=0.0, z=1.0),  # face down after a forward fall (z: see the fall's drop)
    "nonwear": dict(pitch=90.0, twist=0.0, z=0.75),  # on a table
}
_GROUP = {
    "standing": "upright",
    "walking": "upright",
    "lying": "lying",
    "lying_side": "lying_side",
    "sitting": "sitting",
    "nonwear": "nonwear",
    "fall": "prone",
}
_LABEL = {"lying_side": "lying", "nonwear": "rest", "fall": "falling"}
FALL_DROP_S, FALL_IMPACT_S, FALL_FINAL_Z_M = 0.55, 0.1, 0.12


def _moves(a: str, b: str, rng: np.random.Generator) -> list[tuple[float, str, tuple | None]]:
    """Keyframe moves (duration, pose, (event, event duration) or None) from pose group `a` to `b`. Sitting is the hub:
    one gets up from lying or from the floor by sitting first. Sit-to-stand takes 1.6–3.0 s
    (healthy older adults ≈ 2 s), half of it flexing the trunk forward."""
    if a == b:
        return []
    if (a, b) == ("sitting", "upright"):
        d = float(rng.uniform(1.6, 3.0))
        return [(0.45 * d, "flexed", ("sit_to_stand", d)), (0.55 * d, "upright", None)]
    if (a, b) == ("upright", "sitting"):
        d = float(rng.uniform(1.6, 3.0))
        return [(0.55 * d, "flexed", ("stand_to_sit", d)), (0.45 * d, "sitting", None)]
    if {a, b} in ({"sitting", "lying"}, {"sitting", "lying_side"}):
        return [(2.5, b, None)]
    if {a, b} == {"lying", "lying_side"}:
        return [(2.0, b, None)]
    if "nonwear" in (a, b) or (a == "prone" and b == "sitting"):
        return [(2.0 if a != "prone" else 3.0, b, None)]
    if a == "upright" and b == "prone":
        raise ValueError("a fall is not a keyframe move")
    return _moves(a, "sitting", rng) + _moves("sitting", b, rng)


def patient_motion(plan: DayPlan, rate_hz: float = 200.0, seed: int = 0, rest_s: float = 10.0):
    """The planned day as a `sim.motion.Motion`: orientation, position and specific force
    mutually consistent (gyro = the orientation's rate), for `sim.simulate` and the emulator.
    `render_day` is the fast stand-in the long benchmarks use; this one is what a device sees.

    Postures are keyframed trunk poses with smooth transitions (sit-to-stand through a forward
    flexion, 1.6–3.0 s; events `sit_to_stand` / `stand_to_sit` with their true durations),
    taken out of the start of the following segment; walks are `sim.gait.walk` (straight, at
    the plan's cadence and speed; `step` events are the heel strikes); a fall is a forward
    drop onto the floor (≈ 6 g impact, as `scenarios.fall`) followed by lying face down; the
    wearer breathes (0.25 Hz) whenever the sensor is worn, except in the first `rest_s` (lying
    still: the start-up calibration's window; the plan's first segment must be long enough)."""
    from . import gait, keyframes, rotation
    from .motion import build, time_grid
    from .signals import linear_phase, ramp_sequence, smoothstep

    rng = np.random.default_rng([seed, plan.day, 7])
    end = max(s.start_s + s.duration_s for s in plan.segments)
    t = time_grid(end, rate_hz)
    kf: list = []
    events: list[dict] = []
    walks = []
    falls = []
    worn_moves = []
    group = _GROUP[plan.segments[0].kind]
    start_pose = dict(_POSE[group], yaw=0.0, roll=0.0)
    cadence_default = plan.cadence_spm
    for s in plan.segments:
        target = _GROUP[s.kind]
        label = _LABEL.get(s.kind, s.kind)
        if s.kind == "fall":
            falls.append(s.start_s)
            kf.append(keyframes.Segment(FALL_DROP_S + FALL_IMPACT_S, "falling", _POSE["prone"]))
            if s.duration_s > FALL_DROP_S + FALL_IMPACT_S:
                kf.append(keyframes.Segment(s.duration_s - FALL_DROP_S - FALL_IMPACT_S, "lying", {}))
            events.append(
                {"type": "fall", "time_s": s.start_s, "impact_time_s": s.start_s + FALL_DROP_S + 0.5 * FALL_IMPACT_S}
            )
            group = "prone"
            continue
        if group == "prone" and s.kind == "lying":
            target, label = "prone", "lying"  # the long lie on the floor, face down
        moves = _moves(group, target, rng)
        total = sum(d for d, _, _ in moves)
        # A transition takes at most 80 % of the segment it leads into (compressed days).
        scale = min(1.0, 0.8 * s.duration_s / total) if total else 1.0
        now = s.start_s
        for d, pose, ev in moves:
            kf.append(keyframes.Segment(d * scale, "transition", _POSE[pose]))
            if ev:
                events.append({"type": ev[0], "time_s": now, "duration_s": ev[1] * scale})
            now += d * scale
        if group == "prone" and target != "prone":
            events.append({"type": "got_up_from_floor", "time_s": s.start_s})
            falls.append(-(s.start_s + total * scale))  # negative: when the floor drop is undone
        if "nonwear" in (group, target):
            worn_moves.append((s.start_s, max(total * scale, 1e-3), 0.0 if target == "nonwear" else 1.0))
        kf.append(keyframes.Segment(s.start_s + s.duration_s - now, label, _POSE[target]))
        if s.kind == "walking":
            step_s = 60.0 / (s.cadence_spm or cadence_default)
            n_steps = int((s.duration_s - total * scale) / step_s)
            if n_steps >= 2:
                fall_next = any(
                    f.kind == "fall" and abs(f.start_s - (s.start_s + s.duration_s)) < 1e-6 for f in plan.segments
                )
                p = gait.GaitParams(
                    step_period_s=step_s,
                    speed_m_s=s.speed_m_s or plan.speed_m_s,
                    phases_rad=tuple(rng.uniform(-0.3, 0.3, 3)),
                )
                t0 = s.start_s + total * scale
                if fall_next:
                    w = gait.walk(
                        t,
                        t0,
                        n_steps + 2,
                        0.0,
                        [],
                        p,
                        stop="abrupt",
                        stop_s=s.start_s + s.duration_s,
                        stop_duration_s=FALL_DROP_S + FALL_IMPACT_S,
                    )
                else:
                    w = gait.walk(t, t0, n_steps, 0.0, [], p)
                walks.append(w)
                events += [e for e in w.events if e["time_s"] < s.start_s + s.duration_s]
        group = target
    ch, labels, _ = keyframes.run(t, start_pose, kf)
    for w in walks:
        ch["yaw"], ch["pitch"], ch["roll"] = ch["yaw"] + w.yaw, ch["pitch"] + w.pitch, ch["roll"] + w.roll
        ch["x"], ch["y"], ch["z"] = ch["x"] + w.x, ch["y"] + w.y, ch["z"] + w.z
        labels[(w.envelope.v > 0.5) & (labels != "falling")] = "walking"
    drop_m = _POSE["upright"]["z"] - FALL_FINAL_Z_M
    for tf in falls:
        if tf >= 0:  # the drop: near free fall, stopped within the impact (peak ≈ g + 1.875 v / impact)
            fall_s = FALL_DROP_S + FALL_IMPACT_S
            v_peak = 2.0 * drop_m / fall_s
            vz = -v_peak * (smoothstep(t, tf, FALL_DROP_S) - smoothstep(t, tf + FALL_DROP_S, FALL_IMPACT_S))
            ch["z"] = ch["z"] + vz.integral(t)
        else:  # getting up: the keyframes take the pose, this takes back the drop
            ch["z"] = ch["z"] + drop_m * smoothstep(t, -tf - 3.0, 3.0)
    worn = ramp_sequence(t, 0.0 if plan.segments[0].kind == "nonwear" else 1.0, worn_moves)
    if rest_s > 0:
        worn = worn * smoothstep(t, rest_s, 2.0)
    breath = worn * (0.02 * linear_phase(t, 0.0, 2.0 * np.pi * 0.25).sin())  # 0.05 m/s² peak
    ch["z"] = ch["z"] + breath
    track = rotation.compose(
        rotation.euler_zyx(t, ch["yaw"], ch["pitch"], ch["roll"]),
        rotation.fixed_axis(np.array([0.0, 0.0, 1.0]), ch["twist"]),
    )
    events.sort(key=lambda e: e["time_s"])
    opts = {"day": plan.day, "cadence_spm": plan.cadence_spm, "speed_m_s": plan.speed_m_s, "rest_s": rest_s}
    return build("patient-day", t, track, (ch["x"], ch["y"], ch["z"]), labels, events, opts)
