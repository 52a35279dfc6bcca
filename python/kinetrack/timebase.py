"""Clock time: a recording's device seconds (time 0 = its first sample) tied to an instant in
UTC and to the patient's zone, so days are cut at local midnight and tables and reports show
local wall-clock time. A day across a daylight-saving change is 23 or 25 hours long.

Time given as datetimes is converted explicitly: tz-aware input (pandas, `datetime`) is taken
at its instant; naive input (numpy `datetime64`, naive pandas or `datetime`) is refused unless
the caller says which zone it is in. Numbers are seconds and stay numbers."""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import date, datetime, timedelta, timezone
from typing import Any
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

import numpy as np

from .constants import GRAVITY_M_S2  # noqa: F401 - re-exported for the device readers
from .errors import KinetrackError

DAY_S = 86400.0


class ZoneError(KinetrackError):
    """An unknown zone, or naive times given without one."""


def check_zone(tz: str) -> ZoneInfo:
    """The ZoneInfo of an IANA name, or a ZoneError naming it."""
    if not isinstance(tz, str) or not tz:
        raise ZoneError(f"a time zone must be an IANA name such as 'Europe/Berlin'; got {tz!r}")
    try:
        return ZoneInfo(tz)
    except (ZoneInfoNotFoundError, ValueError):
        raise ZoneError(f"unknown time zone {tz!r} (an IANA name such as 'Europe/Berlin')") from None


def format_offset(offset_s: float) -> str:
    sign = "-" if offset_s < 0 else "+"
    m = int(round(abs(offset_s) / 60))
    return f"{sign}{m // 60:02d}:{m % 60:02d}"


_OFFSET = re.compile(r"([+-])\s*(\d{1,2})(?::?(\d{2}))?(?::(\d{2}))?")


def parse_offset(text: str) -> float | None:
    """Seconds east of UTC in "-05:00:00", "GMT -04:00", "+0100", "UTC"; None if absent."""
    t = text.strip().upper().replace("GMT", "").replace("UTC", "").strip()
    if not t:
        return 0.0 if text.strip() else None
    m = _OFFSET.fullmatch(t)
    if not m:
        return None
    s = (int(m.group(2)) * 3600 + int(m.group(3) or 0) * 60 + int(m.group(4) or 0)) * (-1 if m.group(1) == "-" else 1)
    return float(s)


def fixed_offset_zone(offset_s: float) -> str | None:
    """The IANA name of a whole-hour fixed offset ("Etc/GMT+5" is UTC-05:00; the sign is
    POSIX's), "UTC" for zero, None when no IANA zone has that offset."""
    if offset_s == 0:
        return "UTC"
    if offset_s % 3600 != 0 or abs(offset_s) > 14 * 3600:
        return None
    h = int(-offset_s // 3600)
    return f"Etc/GMT{h:+d}"


def localize(naive: datetime, tz: str) -> datetime:
    """A wall-clock time in `tz` as an aware datetime (an ambiguous hour is taken as its first
    occurrence, a skipped one as the offset before the change)."""
    if naive.tzinfo is not None:
        raise ZoneError("localize takes a naive wall-clock time")
    return naive.replace(tzinfo=check_zone(tz))


def is_datetime_like(x: Any) -> bool:
    """A datetime64 array, a pandas datetime index/series (naive or tz-aware) or datetime objects."""
    dtype = getattr(x, "dtype", None)
    if dtype is not None and (getattr(dtype, "kind", "") == "M" or str(dtype).startswith("datetime64")):
        return True
    if dtype is not None and getattr(dtype, "kind", "") != "O":
        return False
    first = next(iter(x), None) if isinstance(x, (list, tuple)) or dtype is not None else None
    return isinstance(first, (datetime, date, np.datetime64))


def as_time_s(time: Any, *, tz: str | None = None) -> tuple[np.ndarray, datetime | None]:
    """Time stamps as (seconds since the first, instant of the first in UTC).

    - numbers (int/float array): seconds already; returned as float64, instant unknown (None);
    - tz-aware pandas DatetimeIndex/Series or datetimes: taken at their instants;
    - numpy datetime64, naive pandas or naive datetimes: wall-clock times in `tz`; without `tz`
      a ZoneError (they used to be taken silently as seconds or as UTC)."""
    import pandas as pd

    if isinstance(time, pd.Series):
        time = pd.DatetimeIndex(time) if pd.api.types.is_datetime64_any_dtype(time.dtype) else time.to_numpy()
    if isinstance(time, (list, tuple)) and time and isinstance(time[0], datetime):
        aware = [t.tzinfo is not None for t in time]
        if any(aware) and not all(aware):
            raise ZoneError("a mix of naive and tz-aware datetimes; give them all one kind")
        time = pd.DatetimeIndex(time) if all(aware) else np.array(time, dtype="datetime64[ns]")
    if isinstance(time, pd.DatetimeIndex):
        idx = time
        if idx.tz is None:
            if tz is None:
                raise ZoneError(
                    "naive datetimes (no zone) cannot be placed in time; give the zone they are in "
                    "(tz='Europe/Berlin', or tz='UTC'), or pass tz-aware times"
                )
            check_zone(tz)
            idx = idx.tz_localize(tz, ambiguous="infer", nonexistent="raise")
        ns = idx.tz_convert("UTC").asi8
        return _rel(ns)
    arr = np.asarray(time)
    if np.issubdtype(arr.dtype, np.datetime64):
        if tz is None:
            raise ZoneError(
                "numpy datetime64 carries no zone; give the zone the times are in (tz='Europe/Berlin', or tz='UTC')"
            )
        return as_time_s(pd.DatetimeIndex(arr.astype("datetime64[ns]")), tz=tz)
    if arr.dtype == object:
        raise ZoneError(
            f"time of unknown kind ({type(arr.flat[0]).__name__ if arr.size else 'empty'}); give seconds or datetimes"
        )
    if not np.issubdtype(arr.dtype, np.number):
        raise KinetrackError(f"time must be seconds or datetimes; got dtype {arr.dtype}")
    return arr.astype(np.float64), None


def _rel(ns: np.ndarray) -> tuple[np.ndarray, datetime | None]:
    if len(ns) == 0:
        return np.zeros(0), None
    t0 = int(ns[0])
    start = datetime(1970, 1, 1, tzinfo=timezone.utc) + timedelta(microseconds=t0 // 1000)
    return (ns - t0).astype(np.float64) / 1e9, start


@dataclass(frozen=True)
class Clock:
    """Device seconds ↔ the patient's wall clock. `start_utc`: instant of device time 0
    (tz-aware) or None when unknown; then days are cut `day_offset_s` after time 0 and labels
    are on the recording clock."""

    start_utc: datetime | None = None
    tz: str = "UTC"
    day_offset_s: float = 0.0

    def __post_init__(self) -> None:
        if self.start_utc is not None and (not isinstance(self.start_utc, datetime) or self.start_utc.tzinfo is None):
            raise ZoneError("the recording start must carry a time zone (e.g. 2026-03-29T06:00:00+00:00)")
        check_zone(self.tz)

    @property
    def known(self) -> bool:
        return self.start_utc is not None

    @property
    def zone(self) -> ZoneInfo:
        return ZoneInfo(self.tz)

    @property
    def zone_label(self) -> str:
        if not self.known:
            return "recording clock (start time unknown; days cut at the given offset)"
        return self.tz

    def local(self, t_s: float) -> datetime:
        """Wall-clock time of device second `t_s` (aware in the zone; naive on the recording
        clock when the start is unknown)."""
        if not self.known:
            return datetime(2000, 1, 1) + timedelta(seconds=float(t_s) + self.day_offset_s)
        return (self.start_utc + timedelta(seconds=float(t_s))).astimezone(self.zone)

    def device_s(self, when: datetime) -> float:
        """Device second of a wall-clock time (naive: in the patient's zone) or an instant."""
        if not self.known:
            return (when.replace(tzinfo=None) - datetime(2000, 1, 1)).total_seconds() - self.day_offset_s
        if when.tzinfo is None:
            when = when.replace(tzinfo=self.zone)
        return (when.astimezone(timezone.utc) - self.start_utc).total_seconds()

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
        """Device seconds of the local midnights from the last one at or before t0 to the first
        after t1 (consecutive ones are 23, 24 or 25 h apart)."""
        m = self._at_hour(t0_s, t1_s, 0)
        keep = np.flatnonzero(m <= t0_s)
        return m[keep[-1] :] if len(keep) else m

    def noons(self, t0_s: float, t1_s: float) -> np.ndarray:
        n = self._at_hour(t0_s, t1_s, 12)
        keep = np.flatnonzero(n <= t0_s)
        return n[keep[-1] :] if len(keep) else n

    def days(self, t0_s: float, t1_s: float) -> list[tuple[date, float, float]]:
        """(local date, start, end) in device seconds of every local day the span [t0, t1]
        touches; the first and last are the whole days, not clipped to the span."""
        m = self.midnights(t0_s, t1_s)
        out = []
        for a, b in zip(m[:-1], m[1:]):
            if b <= t0_s or a > t1_s:
                continue
            d = self.local(a + 1.0)
            out.append((date(d.year, d.month, d.day), float(a), float(b)))
        return out

    def hhmm(self, t_s: float) -> str:
        return self.local(t_s).strftime("%H:%M")

    def stamp(self, t_s: float) -> str:
        return self.local(t_s).strftime("%a %d %b %H:%M")

    def iso(self, t_s: float) -> str:
        """Local time with its offset, e.g. 2026-03-29T03:00:00+02:00."""
        return self.local(t_s).isoformat(timespec="seconds")

    def date(self, t_s: float) -> str:
        return self.local(t_s).strftime("%a %d %b %Y") if self.known else f"day {int(t_s // DAY_S)}"

    def labels(self, t_s: np.ndarray, fmt: str = "%Y-%m-%d %H:%M:%S%z") -> list[str]:
        """Local clock labels of many device seconds."""
        import pandas as pd

        t = np.asarray(t_s, dtype=np.float64)
        if not self.known:
            base = pd.Timestamp("2000-01-01") + pd.to_timedelta(t + self.day_offset_s, unit="s")
            return list(base.strftime(fmt.replace("%z", "")))
        idx = pd.Timestamp(self.start_utc) + pd.to_timedelta(t, unit="s")
        return list(pd.DatetimeIndex(idx).tz_convert(self.tz).strftime(fmt))
