"""Reduce IMU data to what the thesis device (Nelson 2005) would have measured: irregular
≈ 30 Hz sampling (the integrating ADC's conversion time varies with the input, so packet
intervals vary), accelerometer clipped at ±1.7 g (ADXL203), gyroscope at ±150 °/s (ADXRS150).
Reusable by any benchmark that asks "how would the thesis hardware do on this data?"."""

from __future__ import annotations

import numpy as np

from ..constants import GRAVITY_M_S2, clipped

G_M_S2 = GRAVITY_M_S2  # kinetrack.constants
ACC_RANGE_M_S2 = 1.7 * G_M_S2
GYR_RANGE_RAD_S = np.deg2rad(150.0)
NOMINAL_RATE_HZ = 30.0
# Packet intervals: 7,868–14,972 CPU cycles per conversion (thesis notes) spread the interval
# by about ±30 % around the mean; ticks are 1/512 s.
INTERVAL_SPREAD = 0.3
TICK_S = 1.0 / 512.0


def add_argument(p, help: str = "reduce the data to the thesis device") -> None:
    """The `--as-thesis-device` option every benchmark takes."""
    p.add_argument("--as-thesis-device", action="store_true", help=f"{help} (irregular ≈30 Hz, ±1.7 g, ±150 °/s)")


def clipped_counts(acc_m_s2, gyr_rad_s) -> dict[str, np.ndarray]:
    """Samples per axis at the thesis parts' rails ({"acc": (3,), "gyr": (3,)}): what the
    hardware cannot capture. Divide by the sample count for `clip_fraction_*` records."""
    return {
        "acc": clipped(acc_m_s2, ACC_RANGE_M_S2).sum(axis=0),
        "gyr": clipped(gyr_rad_s, GYR_RANGE_RAD_S).sum(axis=0),
    }


def uniform_grid(time_s, *columns) -> tuple[np.ndarray, float, list[np.ndarray]]:
    """(grid time_s, interval, columns on the grid): samples on real timestamps (irregular,
    with duplicates or gaps) interpolated linearly onto a uniform grid at their median interval,
    from the first sample to the last, for peers and filters that assume a fixed rate."""
    time_s = np.asarray(time_s, dtype=np.float64)
    dt = float(np.median(np.diff(time_s)))
    t = time_s[0] + dt * np.arange(int(np.floor((time_s[-1] - time_s[0]) / dt + 0.5)) + 1)
    return t, dt, [np.column_stack([np.interp(t, time_s, c[:, i]) for i in range(c.shape[1])]) for c in columns]


def sample_times(t0_s: float, t1_s: float, seed: int = 0) -> np.ndarray:
    """Irregular sample times on the device's 512 Hz tick grid between t0 and t1."""
    rng = np.random.default_rng(seed)
    mean = 1.0 / NOMINAL_RATE_HZ
    n_max = int((t1_s - t0_s) / (mean * (1 - INTERVAL_SPREAD))) + 2
    steps = mean * (1.0 + INTERVAL_SPREAD * rng.uniform(-1.0, 1.0, n_max))
    steps = np.maximum(np.round(steps / TICK_S), 1.0) * TICK_S
    t = t0_s + np.concatenate([[0.0], np.cumsum(steps)])
    return t[t <= t1_s]


def reduce(time_s, acc_m_s2, gyr_rad_s, seed: int = 0):
    """Returns (time_s, acc_m_s2, gyr_rad_s, index) at the device's times; `index` is the
    nearest original sample of each (for comparing with a reference at the original rate).

    The device samples its (analogue, band-limited) signals at one instant per packet; the
    value at that instant is interpolated linearly from the original samples, then clipped."""
    time_s = np.asarray(time_s, dtype=np.float64)
    t = sample_times(time_s[0], time_s[-1], seed)
    gyr = np.column_stack([np.interp(t, time_s, gyr_rad_s[:, i]) for i in range(3)])
    acc = np.column_stack([np.interp(t, time_s, acc_m_s2[:, i]) for i in range(3)])
    np.clip(gyr, -GYR_RANGE_RAD_S, GYR_RANGE_RAD_S, out=gyr)
    np.clip(acc, -ACC_RANGE_M_S2, ACC_RANGE_M_S2, out=acc)
    idx = np.clip(np.searchsorted(time_s, t), 0, len(time_s) - 1)
    prev = np.clip(idx - 1, 0, len(time_s) - 1)
    idx = np.where(np.abs(time_s[prev] - t) < np.abs(time_s[idx] - t), prev, idx)
    return t, acc, gyr, idx
