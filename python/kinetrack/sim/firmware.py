"""Firmware timing: when each of the nine data fields is sampled and when each packet is sent.

Thesis device (Appendix C.1 `main.c`, §5.3): two 4:1 multiplexers and a direct input feed a triple
integrating ADC. Conversion j (0..3) of a packet samples field j (multiplexer 1), field 4+j
(multiplexer 2) and field 8 (direct, overwritten every conversion, so the packet carries the
4th); after the 4th conversion all nine slots are filled and the packet is sent: the sleep
counter (512 Hz tick) is read first, then 22 bytes go out at 115200 baud 8N1.

The conversion is modelled as dual-slope: a fixed integration phase (the 7,868-cycle conversion
time at 0 V) over which the inputs are averaged, then a run-down proportional to the largest of
the three input levels (up to 14,972 cycles at full scale). The thesis's cycle counts are read as
ADC-clock cycles at 24 MHz / 16 = 1.5 MHz: that gives ≈ 30 packets/s at rest, as reported; with
CPU cycles it would be ≈ 500/s. See docs/simulator.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# conversion j of a packet → the three data fields it samples (mux 1, mux 2, direct)
CONVERSION_FIELDS = np.array([[0, 4, 8], [1, 5, 8], [2, 6, 8], [3, 7, 8]])


@dataclass(frozen=True)
class ThesisTiming:
    cpu_hz: float = 24e6
    adc_clock_divider: float = 16.0
    cycles_at_zero: float = 7868.0
    cycles_at_full: float = 14972.0
    baud: float = 115200.0
    bits_per_byte: int = 10  # 8N1: start + 8 data + stop
    packet_bytes: int = 22
    loop_cycles: float = 300.0  # read three results, switch multiplexers, restart (CPU cycles)
    jitter_cycles: float = 200.0  # main-loop polling latency, uniform 0..this
    boot_s: float = 0.02  # power-on to the first conversion

    @property
    def integration_s(self) -> float:
        return self.cycles_at_zero * self.adc_clock_divider / self.cpu_hz

    @property
    def rundown_full_s(self) -> float:
        return (self.cycles_at_full - self.cycles_at_zero) * self.adc_clock_divider / self.cpu_hz

    @property
    def byte_s(self) -> float:
        return self.bits_per_byte / self.baud

    @property
    def send_block_s(self) -> float:
        """`send_sample()` returns once the last byte is in the (one-byte) transmit buffer."""
        return (self.packet_bytes - 1) * self.byte_s


@dataclass
class Schedule:
    """Per packet (M): tick latch / send start, end of the last byte; per field (M,9): the
    integration window [window_start_s, window_end_s] and its mid-time `sample_time_s`."""

    send_time_s: np.ndarray
    send_end_s: np.ndarray
    window_start_s: np.ndarray
    window_end_s: np.ndarray

    @property
    def sample_time_s(self) -> np.ndarray:
        return 0.5 * (self.window_start_s + self.window_end_s)


WindowAverage = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (a (K,), b (K,)) -> (K, 9) counts


def thesis_schedule(
    avg: WindowAverage,
    t_end_s: float,
    adc_bits: int,
    timing: ThesisTiming,
    rng: np.random.Generator,
    max_iter: int = 40,
) -> Schedule:
    """Solve the level-dependent conversion times by fixed-point iteration.

    Each conversion's duration depends on its own input levels, which depend on when it runs.
    The dependency is causal and weak (a level change shifts later conversions by ≤ 4.7 ms), so
    Jacobi iteration from mid-scale levels converges to the sequential solution in a few rounds.
    """
    full = float(2**adc_bits)
    n_conv = 4 * (int(t_end_s * 45.0) + 2)  # the rate can never exceed ~42 packets/s
    j = np.arange(n_conv) % 4
    gap = (timing.loop_cycles + rng.uniform(0.0, timing.jitter_cycles, n_conv)) / timing.cpu_hz
    gap = gap + np.where(j == 3, timing.send_block_s, 0.0)
    t_int, t_rd = timing.integration_s, timing.rundown_full_s
    fields = CONVERSION_FIELDS[j]  # (C,3)
    level = np.full(n_conv, 0.5)
    start = None
    for _ in range(max_iter):
        dur = t_int + t_rd * level + gap
        new_start = timing.boot_s + np.concatenate([[0.0], np.cumsum(dur[:-1])])
        converged = start is not None and np.max(np.abs(new_start - start)) < 1e-10
        start = new_start
        if converged:
            break
        ok = start + t_int <= t_end_s
        counts = avg(start[ok], start[ok] + t_int)  # (K,9)
        sampled = np.take_along_axis(counts, fields[ok], axis=1)
        level = level.copy()
        level[ok] = np.clip(sampled.max(axis=1) / full, 0.0, 1.0)
    else:
        raise RuntimeError("thesis firmware timing did not converge")  # a bug, not bad input

    conv_end = start + t_int + t_rd * level
    send = conv_end[3::4] + gap[3::4] - timing.send_block_s  # after reading the 4th conversion
    keep = int(np.searchsorted(send, t_end_s, side="right"))
    keep = min(keep, n_conv // 4)
    c0 = 4 * np.arange(keep)
    ws = np.empty((keep, 9))
    for jj in range(4):
        ws[:, jj] = start[c0 + jj]
        ws[:, 4 + jj] = start[c0 + jj]
    ws[:, 8] = start[c0 + 3]  # the direct input keeps the packet's last conversion
    send = send[:keep]
    return Schedule(send, send + timing.packet_bytes * timing.byte_s, ws, ws + t_int)


@dataclass(frozen=True)
class RegularTiming:
    """A modern IMU: all channels sampled together at a regular output data rate (its own
    oscillator, a little off nominal); the MCU reads each sample and sends it at once."""

    rate_hz: float
    rate_error_ppm: float = 0.0
    read_latency_s: float = 2e-4
    baud: float = 115200.0
    packet_bytes: int = 22
    boot_s: float = 0.02


def regular_schedule(t_end_s: float, timing: RegularTiming, rng: np.random.Generator) -> Schedule:
    period = 1.0 / (timing.rate_hz * (1.0 + 1e-6 * timing.rate_error_ppm))
    first = timing.boot_s + rng.uniform(0.0, period)
    send_block = (timing.packet_bytes - 1) * 10.0 / timing.baud
    if send_block + timing.read_latency_s >= period:
        raise ValueError(f"{timing.packet_bytes}-byte packets at {timing.baud} baud do not fit {timing.rate_hz} Hz")
    n = int(np.floor((t_end_s - timing.read_latency_s - first) / period)) + 1
    t = first + period * np.arange(max(n, 0))
    ws = np.repeat(t[:, None], 9, axis=1)
    send = t + timing.read_latency_s
    return Schedule(send, send + timing.packet_bytes * 10.0 / timing.baud, ws, ws.copy())


def ticks_at(time_s: np.ndarray, tick_hz: float, error_ppm: float, phase: float, reset_s: float) -> np.ndarray:
    """Unwrapped tick counts (int64) read at `time_s`: reset to 0 at `reset_s`, counting at
    `tick_hz·(1 + error_ppm·1e-6)`; `phase` ∈ [0,1) is the sleep timer's phase at reset."""
    return np.floor((np.asarray(time_s) - reset_s) * tick_hz * (1.0 + 1e-6 * error_ppm) + phase).astype(np.int64)


def noise_bandwidth_hz(bandwidth_hz: float, integration_s: float) -> float:
    """Equivalent noise bandwidth of a one-pole low-pass (−3 dB at `bandwidth_hz`) followed by
    averaging over `integration_s` (0 = instantaneous sampling): σ = density·√ENBW.

    Closed form for the mean over T of an Ornstein–Uhlenbeck process with τ = 1/(2π f_c).
    """
    enbw_pole = 0.5 * np.pi * bandwidth_hz
    if integration_s <= 0:
        return float(enbw_pole)
    tau = 1.0 / (2.0 * np.pi * bandwidth_hz)
    r = integration_s / tau
    return float(enbw_pole * 2.0 / r**2 * (r - 1.0 + np.exp(-r)))
