"""Decode and calibrate: wire bytes → frames (the core decoder of the profile's wire format)
→ counts → SI samples (the device profile), and the gate that keeps only usable samples
(finite, time increasing) and counts the rest."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import KinetrackError
from ..timebase import is_datetime_like

# Beyond these no body-worn sensor reads: a value past them is a unit or scaling mistake.
MAX_ACC_M_S2 = 2000.0
MAX_GYR_RAD_S = 200.0


def wire_format(name: str | None):
    """The wire format's registry entry (decoder, words → counts) by name."""
    from ..formats import wire_format as by_name

    return by_name(name)


class DecodeStage:
    """The profile's streaming decoder and calibration; `feed` returns (time_s, acc, gyr)."""

    def __init__(self, profile) -> None:
        self.profile = profile
        self.wire = wire_format(profile.wire_format)
        self.decoder = self.wire.decoder(profile)
        self.mid_scale = profile["adc"]["mid_scale_counts"]
        self.bytes_in = 0

    def _calibrate(self, frames: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(frames["time_s"], np.float64)
        n = len(t)
        if n == 0:
            return t, np.zeros((0, 3)), np.zeros((0, 3))
        cal = self.profile.apply(self.wire.counts(self.wire.words_of(frames), self.mid_scale))
        acc = np.asarray(cal.acc_m_s2, np.float64).reshape(n, 3)
        gyr = np.asarray(cal.gyr_rad_s, np.float64).reshape(n, 3)
        return t, acc, gyr

    def feed(self, data: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        self.bytes_in += len(data)
        return self._calibrate(self.decoder.feed(bytes(data)))

    def finish(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._calibrate(self.decoder.finish())

    def stats(self) -> dict[str, int]:
        return {k: int(v) for k, v in dict(self.decoder.stats()).items()}

    def get_state(self) -> dict[str, Any]:
        return {"decoder": self.decoder.get_state(), "bytes_in": self.bytes_in}

    def set_state(self, st: dict[str, Any]) -> None:
        self.decoder.set_state(st["decoder"])
        self.bytes_in = int(st["bytes_in"])


def check_samples(time_s, acc_m_s2, gyr_rad_s, ordered: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A caller's sample block as float64 arrays of the right shapes, finite and physically
    possible, time strictly increasing (unless not `ordered`: then the gate drops what goes
    back); anything else is a ValueError naming it. Datetimes are refused: a datetime64 or
    pandas DatetimeIndex would otherwise read as nanoseconds since 1970."""
    if is_datetime_like(time_s):
        raise KinetrackError(
            "time_s must be seconds, not datetimes; convert with kinetrack.timebase.as_time_s(time, tz=...) "
            "(gives seconds and the start instant in UTC)"
        )
    t = np.asarray(time_s, np.float64)
    a = np.asarray(acc_m_s2, np.float64)
    g = np.asarray(gyr_rad_s, np.float64)
    n = t.shape[0] if t.ndim == 1 else -1
    if n < 0 or a.shape != (n, 3) or g.shape != (n, 3):
        raise KinetrackError(
            f"samples must be time_s (N,), acc_m_s2 (N, 3), gyr_rad_s (N, 3); got {t.shape}, {a.shape}, {g.shape}"
        )
    for name, x in (("time_s", t), ("acc_m_s2", a), ("gyr_rad_s", g)):
        if not np.isfinite(x).all():  # one flat pass; the row is found only on failure
            bad = ~np.isfinite(x) if x.ndim == 1 else ~np.isfinite(x).all(axis=1)
            raise KinetrackError(f"{name} row {int(np.argmax(bad))} is not finite")
    for name, x, lim, unit in (("acc_m_s2", a, MAX_ACC_M_S2, "m/s²"), ("gyr_rad_s", g, MAX_GYR_RAD_S, "rad/s")):
        big = np.abs(x) > lim
        if big.any():
            i = int(np.argmax(big.any(axis=1)))
            raise KinetrackError(f"{name} row {i} is {x[i].tolist()} — beyond ±{lim:g} {unit}; wrong units?")
    if ordered and n > 1 and np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0)) + 1
        raise KinetrackError(f"time_s goes backwards or repeats at sample {i} of the block")
    return t, a, g


class SampleGate:
    """Keeps samples with time after the last kept one (decoded time can jump back on a
    damaged tick or a device restart) and counts what it drops."""

    def __init__(self) -> None:
        self.last_t = -np.inf
        self.kept = 0
        self.dropped_time = 0

    def apply(self, t, a, g) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if len(t) == 0:
            return t, a, g
        run_max = np.maximum.accumulate(np.concatenate([[self.last_t], t]))[:-1]
        keep = t > run_max
        self.dropped_time += int(len(t) - np.count_nonzero(keep))
        if not keep.all():
            t, a, g = t[keep], a[keep], g[keep]
        if len(t):
            self.last_t = float(t[-1])
        self.kept += len(t)
        return t, a, g

    def get_state(self) -> dict[str, Any]:
        return {"last_t": self.last_t, "kept": self.kept, "dropped_time": self.dropped_time}

    def set_state(self, st: dict[str, Any]) -> None:
        self.last_t, self.kept, self.dropped_time = float(st["last_t"]), int(st["kept"]), int(st["dropped_time"])
