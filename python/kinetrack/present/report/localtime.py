"""Device seconds on the patient's local clock, for the report: local midnights (the days),
local noons (the sleep windows), wall-clock labels. Interim home of these helpers until the
project's `kinetrack.timebase` lands; the report then uses that module instead.

A recording whose start is unknown has no wall clock: days are then cut `day_offset_s` after
time 0 (the recording clock), and the report says so instead of naming a zone."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta, timezone
from zoneinfo import ZoneInfo

import numpy as np

from ...errors import KinetrackError

DAY_S = 86400.0


@dataclass(frozen=True)
class Clock:
    start_utc: datetime | None = None  # device time 0 (timezone-aware)
    tz: str = "UTC"  # IANA zone of the patient
    day_offset_s: float = 0.0  # without start_utc: seconds after midnight at time 0

    def __post_init__(self) -> None:
        if self.start_utc is not None and self.start_utc.tzinfo is None:
            raise KinetrackError("the recording start must carry a timezone (e.g. 2026-03-29T06:00:00+00:00)")
        try:
            ZoneInfo(self.tz)
        except Exception as exc:  # noqa: BLE001 - any lookup failure is an unknown zone
            raise KinetrackError(f"unknown time zone {self.tz!r}") from exc

    @property
    def known(self) -> bool:
        return self.start_utc is not None

    @property
    def zone_label(self) -> str:
        if not self.known:
            return "recording clock (start time unknown; days cut at the given offset)"
        return self.tz

    def local(self, t_s: float) -> datetime:
        """Wall-clock time of device second `t_s` (naive on the recording clock)."""
        if not self.known:
            return datetime(2000, 1, 1) + timedelta(seconds=float(t_s) + self.day_offset_s)
        return (self.start_utc + timedelta(seconds=float(t_s))).astimezone(ZoneInfo(self.tz))

    def device_s(self, local: datetime) -> float:
        """Device second of a wall-clock time (naive: in the patient's zone)."""
        if not self.known:
            return (local - datetime(2000, 1, 1)).total_seconds() - self.day_offset_s
        if local.tzinfo is None:
            local = local.replace(tzinfo=ZoneInfo(self.tz))
        return (local.astimezone(timezone.utc) - self.start_utc).total_seconds()

    def _at_hour(self, t0_s: float, t1_s: float, hour: int) -> np.ndarray:
        first = self.local(t0_s)
        day = datetime(first.year, first.month, first.day) - timedelta(days=1)
        out = []
        while True:
            t = self.device_s(day + timedelta(hours=hour))
            out.append(t)
            if t > t1_s:
                break
            day += timedelta(days=1)
        return np.asarray(out)

    def midnights(self, t0_s: float, t1_s: float) -> np.ndarray:
        """Device seconds of the local midnights from the one before t0 to the first after t1
        (a DST day is 23 or 25 h long)."""
        m = self._at_hour(t0_s, t1_s, 0)
        keep = np.flatnonzero(m <= t0_s)
        return m[keep[-1] :] if len(keep) else m

    def noons(self, t0_s: float, t1_s: float) -> np.ndarray:
        n = self._at_hour(t0_s, t1_s, 12)
        keep = np.flatnonzero(n <= t0_s)
        return n[keep[-1] :] if len(keep) else n

    def hhmm(self, t_s: float) -> str:
        return self.local(t_s).strftime("%H:%M")

    def stamp(self, t_s: float) -> str:
        return self.local(t_s).strftime("%a %d %b %H:%M")

    def date(self, t_s: float) -> str:
        return self.local(t_s).strftime("%a %d %b %Y") if self.known else f"day {int(t_s // DAY_S)}"
