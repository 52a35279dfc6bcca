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

G = 9.80665
DAY_S = 86400.0
POSTURE_PITCH_DEG = {"lying": -85.0, "lying_side": -88.0, "sitting": -20.0, "standing": 2.0,
                     "walking": 5.0, "nonwear": 90.0}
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
        return {"day": self.day, "steps": steps, "walking_min": dur("walking") / 60.0,
                "lying_h": dur("lying", "lying_side") / 3600.0, "sitting_h": dur("sitting") / 3600.0,
                "standing_h": dur("standing") / 3600.0, "nonwear_h": dur("nonwear") / 3600.0,
                "cadence_spm": self.cadence_spm, "gait_speed_m_s": self.speed_m_s,
                "falls": sum(1 for s in self.segments if s.kind == "fall")}


def plan_days(n_days: int, seed: int = 0, decline_start_day: int | None = None,
              decline_per_day: float = 0.01, fall_day: int | None = None,
              nonwear_day: int | None = None, day_fraction: float = 1.0) -> list[DayPlan]:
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
                add("standing", float(rng.uniform(20, 60)) * f ** 0.5)
                add("walking", float(rng.uniform(60, 600)) * f ** 0.5, cadence_spm=cadence, speed_m_s=speed)
                n_walks -= 1
            elif r < 0.8:
                add("sitting", float(rng.uniform(600, 3600)) * f)
            else:
                add("standing", float(rng.uniform(60, 900)) * f)
            if d == nonwear_day and 12 * 3600 * f < t < 13 * 3600 * f:
                add("nonwear", 2.0 * 3600.0 * f)
            if d == fall_day and 15 * 3600 * f < t and not any(s.kind == "fall" for s in segs):
                add("walking", 30.0, cadence_spm=cadence, speed_m_s=speed)
                add("fall", 1.0)
                add("lying", 20.0 * 60.0 * f ** 0.5)  # a long lie on the floor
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
    return np.column_stack([np.cos(pitch_rad / 2), np.zeros_like(pitch_rad), np.sin(pitch_rad / 2),
                            np.zeros_like(pitch_rad)])


def render_day(plan: DayPlan, rate_hz: float = 100.0, seed: int = 0, day_length_s: float = DAY_S,
               window_s: tuple[float, float] | None = None) -> DaySamples:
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
                acc_e[a + fa:a + fb, :] += 0.6 * np.sin(2 * np.pi * 1.0 * (seg_t[fa:fb] - t_f))[:, None] * rng.uniform(-1, 1, 3)
        if s.kind == "walking":
            f = s.cadence_spm / 60.0
            phase = 2 * np.pi * f * seg_t
            env = np.clip(np.minimum(seg_t, s.duration_s - seg_t) / 1.0, 0.0, 1.0)
            acc_e[a:b, 2] += env * (1.6 * np.cos(phase) + 0.8 * np.cos(2 * phase))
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
            # 0.4 s), then an impact of ~5 g ringing for 60 ms.
            u = np.clip(seg_t / max(s.duration_s, 1e-3), 0.0, 1.0)
            sm = u * u * u * (10 - 15 * u + 6 * u * u)
            dsm = 30 * u * u * (1 - u) ** 2 / max(s.duration_s, 1e-3)
            p0, p1 = np.deg2rad(5.0), np.deg2rad(-85.0)
            pitch[a:b] = p0 + (p1 - p0) * sm
            gyr[a:b, 1] += (p1 - p0) * dsm
            nd, ni = int(0.4 * rate_hz), max(int(0.06 * rate_hz), 1)
            acc_e[max(b - ni - nd, a):max(b - ni, a), 2] -= 0.7 * G
            ring = np.cos(np.linspace(0, 3 * np.pi, ni)) * np.exp(-np.linspace(0, 3, ni))
            acc_e[max(b - ni, a):b, 2] += 4.0 * G * ring[: b - max(b - ni, a)]
            acc_e[max(b - ni, a):b, 0] += 1.5 * G * ring[: b - max(b - ni, a)]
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
    return DaySamples(t + off, acc, gyr, q, labels, np.asarray(ics) + off,
                      [dict(e, time_s=e["time_s"] + off, day=plan.day) for e in events])
