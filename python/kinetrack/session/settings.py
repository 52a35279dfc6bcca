"""`SessionSettings`: what a session runs for one device and patient (placement, orientation
method, rules, falls, the patient's time zone and the instant of device time 0), checked when
built, and the derived day offset that cuts days at the patient's local midnight."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

import numpy as np

from ..errors import KinetrackError
from ..estimate.methods import DEFAULT_THESIS_VARIANT, THESIS_VARIANTS

DAY_S = 86400.0

# How long after a moment its analysis is final: the non-wear decision looks 60 min around a
# 15-min block, so epochs are emitted once 75 min of later samples are in.
SETTLE_S = 4500.0
# Observations are emitted on a grid of device time this fine (the non-wear block).
EMIT_EVERY_S = 900.0
# Epochs kept before the emitted horizon as context for posture smoothing and bouts.
CONTEXT_S = 3600.0
VARIANTS = THESIS_VARIANTS  # estimate.methods


def known_placements() -> tuple[str, ...]:
    """Placements the estimators know (the placement registry, `estimate.methods.PLACEMENTS`)."""
    from ..estimate.methods import PLACEMENTS

    return tuple(PLACEMENTS)


def _finite(name: str, v: float, lo: float = 0.0, strict: bool = True) -> float:
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise KinetrackError(f"{name} must be a number; got {v!r}") from None
    if not math.isfinite(v) or (v <= lo if strict else v < lo):
        raise KinetrackError(f"{name} must be a finite number {'>' if strict else '≥'} {lo}; got {v!r}")
    return v


@dataclass(frozen=True)
class SessionSettings:
    placement: str | None = "lower_back"
    orientation: str | None = None  # "thesis" | "kinetrack" | None (the placement's default)
    rules: list | None = None  # None: the shipped rules; else Rule objects or their names
    # Rules that read fall-detector events only: they see each event as soon as it is
    # detected (seconds), not when the epochs around it are settled.
    fast_rules: tuple[str, ...] = ("fall",)
    with_falls: bool = True
    tz: str = "UTC"
    start_utc: datetime | None = None
    upright_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    variant: str = DEFAULT_THESIS_VARIANT  # thesis filter variant (position baseline, and orientation "thesis")
    startup: bool = True  # start the filter from the start-up calibration of the first seconds
    analyse: bool = True  # False: decode, calibrate and estimate only (tracks, no observations)
    # False: no per-sample position baseline (the thesis filter does not run; tracks' velocity
    # and position are NaN) — for an orientation filter of its own, when nothing reads them.
    position: bool = True
    sensor_height_m: float | None = None
    # The person's body height, m: the step model's pendulum length when the sensor height is
    # not known (analyse.gait.pendulum_length_m).
    height_m: float | None = None
    # Measurement ranges for clipping counts and step flags: the profile's, or these.
    ranges_from_profile: bool = True
    acc_range_m_s2: float | None = None
    gyr_range_rad_s: float | None = None
    # > 0: samples are gathered until they span this many seconds before estimation (and
    # bytes decoded 64 KiB at a time): far fewer core calls for input in small chunks, at the
    # cost of that much latency for the sample outputs. 0: every call is processed at once.
    batch_s: float = 0.0
    settle_s: float = SETTLE_S
    emit_every_s: float = EMIT_EVERY_S
    context_s: float = CONTEXT_S
    filter_params: dict = field(default_factory=dict)  # keyword parameters of the thesis filter
    extra: dict = field(default_factory=dict)  # free-form, carried in the state

    def __post_init__(self) -> None:
        if self.placement is not None:
            if not isinstance(self.placement, str):
                raise KinetrackError(f"placement must be a name; got {self.placement!r}")
            known = known_placements()
            if self.placement.lower() not in known and self.placement != "unknown":
                raise KinetrackError(f"unknown placement {self.placement!r} (known: {', '.join(known)}, unknown)")
        if self.orientation is not None:
            from ..estimate.methods import STREAM_ORIENTATIONS as ORIENTATIONS

            if self.orientation not in ORIENTATIONS:
                raise KinetrackError(
                    f"unknown orientation method {self.orientation!r} (known: {', '.join(ORIENTATIONS)})"
                )
        if self.variant not in VARIANTS:
            raise KinetrackError(f"unknown thesis-filter variant {self.variant!r} (known: {', '.join(VARIANTS)})")
        try:
            from zoneinfo import ZoneInfo

            ZoneInfo(self.tz)
        except Exception:
            raise KinetrackError(f"unknown time zone {self.tz!r} (an IANA name such as 'Europe/Berlin')") from None
        if self.start_utc is not None:
            if not isinstance(self.start_utc, datetime) or self.start_utc.tzinfo is None:
                raise KinetrackError("start_utc must be a time-zone-aware datetime (naive datetimes are refused)")
        if isinstance(self.fast_rules, str) or not all(isinstance(r, str) for r in self.fast_rules):
            raise KinetrackError(f"fast_rules must be a list of rule names; got {self.fast_rules!r}")
        object.__setattr__(self, "fast_rules", tuple(self.fast_rules))
        axis = tuple(_finite("upright_axis component", v, -math.inf) for v in self.upright_axis)
        if len(axis) != 3 or not any(axis):
            raise KinetrackError(f"upright_axis must be three numbers, not all zero; got {self.upright_axis!r}")
        object.__setattr__(self, "upright_axis", axis)
        if self.sensor_height_m is not None:
            h = _finite("sensor_height_m", self.sensor_height_m)
            if h > 3.0:
                raise KinetrackError(f"sensor_height_m {h} m is not a person's; expected 0 < h ≤ 3 m")
        if self.height_m is not None:
            h = _finite("height_m", self.height_m)
            if not 0.5 <= h <= 2.6:
                raise KinetrackError(f"height_m {h} m is not a person's height; expected 0.5–2.6 m (cm instead of m?)")
        for name in ("acc_range_m_s2", "gyr_range_rad_s"):
            if getattr(self, name) is not None:
                _finite(name, getattr(self, name))
        _finite("settle_s", self.settle_s, 0.0, strict=False)
        _finite("batch_s", self.batch_s, 0.0, strict=False)
        _finite("emit_every_s", self.emit_every_s)
        _finite("context_s", self.context_s, 0.0, strict=False)

    @property
    def orientation_method(self) -> str:
        """The orientation filter that runs: the chosen one or the default causal filter of
        the method registry (the same for every placement today)."""
        from ..estimate.methods import DEFAULT_CAUSAL_ORIENTATION

        return self.orientation or DEFAULT_CAUSAL_ORIENTATION

    @property
    def day_offset_s(self) -> float:
        """Seconds after the patient's local midnight at device time 0 (0 when unknown)."""
        if self.start_utc is None:
            return 0.0
        from zoneinfo import ZoneInfo

        local = self.start_utc.astimezone(ZoneInfo(self.tz))
        return local.hour * 3600.0 + local.minute * 60.0 + local.second + local.microsecond / 1e6

    def day_start_s(self, day: int) -> float:
        """Device second of the local midnight that starts day `day` (day 0 holds device
        time 0); a DST day is 23 or 25 h long. Without start_utc days are 86,400 s from 0."""
        if self.start_utc is None:
            return day * DAY_S
        from datetime import time, timedelta
        from zoneinfo import ZoneInfo

        zone = ZoneInfo(self.tz)
        date0 = self.start_utc.astimezone(zone).date()
        midnight = datetime.combine(date0 + timedelta(days=int(day)), time(0), tzinfo=zone)
        return (midnight - self.start_utc).total_seconds()

    def day_of(self, time_s) -> np.ndarray:
        """Day number (see `day_start_s`) of each device time."""
        t = np.asarray(time_s, np.float64)
        d = np.floor((t + self.day_offset_s) / DAY_S).astype(np.int64)
        if self.start_utc is None or not d.size:
            return d
        for k in np.unique(d):  # a few days at most: correct around DST changes
            lo, hi = self.day_start_s(int(k)), self.day_start_s(int(k) + 1)
            m = d == k
            d[m & (t < lo)] -= 1
            d[m & (t >= hi)] += 1
        return d

    def rule_names(self) -> list[str] | None:
        if self.rules is None:
            return None
        return [r if isinstance(r, str) else r.name for r in self.rules]

    def to_dict(self) -> dict[str, Any]:
        return {
            "placement": self.placement,
            "orientation": self.orientation,
            "rules": self.rule_names(),
            "fast_rules": list(self.fast_rules),
            "with_falls": bool(self.with_falls),
            "tz": self.tz,
            "start_utc": None if self.start_utc is None else self.start_utc.isoformat(),
            "upright_axis": list(self.upright_axis),
            "variant": self.variant,
            "startup": bool(self.startup),
            "analyse": bool(self.analyse),
            "position": bool(self.position),
            "sensor_height_m": self.sensor_height_m,
            "height_m": self.height_m,
            "ranges_from_profile": bool(self.ranges_from_profile),
            "acc_range_m_s2": self.acc_range_m_s2,
            "gyr_range_rad_s": self.gyr_range_rad_s,
            "batch_s": float(self.batch_s),
            "settle_s": float(self.settle_s),
            "emit_every_s": float(self.emit_every_s),
            "context_s": float(self.context_s),
            "filter_params": dict(self.filter_params),
            "extra": dict(self.extra),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], rules: list | None = None) -> SessionSettings:
        d = dict(d)
        if d.get("start_utc") is not None:
            d["start_utc"] = datetime.fromisoformat(d["start_utc"])
        d["upright_axis"] = tuple(d["upright_axis"])
        d["fast_rules"] = tuple(d.get("fast_rules", ()))
        if rules is not None:
            d["rules"] = rules
        return cls(**d)
