"""`simulate()`: a scenario seen through a device profile, its sensors and its firmware."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import KinetrackError, ProfileError
from ..formats import DEFAULT_FORMAT, wire_format
from . import firmware, sensors
from .motion import Motion, sample
from .scenarios import scenario as make_scenario
from .stream import DeviceStream

PROFILES_DIR = Path(__file__).resolve().parents[1] / "calibrate" / "profiles"

# Sampling model when a profile does not say (`"sampling"` section): the thesis firmware.
THESIS_SAMPLING = {"mode": "thesis-c1"}
DEFAULT_TICK_ERROR_PPM = {"thesis-c1": 100.0, "simultaneous": 20.0}


def load_profile_dict(device: str | Path) -> dict[str, Any]:
    """A built-in profile by name (`calibrate/profiles/<name>.json`) or a JSON file path."""
    p = Path(device)
    if p.suffix != ".json":
        p = PROFILES_DIR / f"{device}.json"
        if not p.is_file():
            known = sorted(q.stem for q in PROFILES_DIR.glob("*.json"))
            raise ProfileError(f"unknown device {device!r}; known: {', '.join(known)}")
    try:
        doc = json.loads(p.read_text())
    except FileNotFoundError:
        raise ProfileError(f"device profile {p} not found") from None
    except json.JSONDecodeError as exc:
        raise ProfileError(f"device profile {p} is not valid JSON: {exc}") from None
    for key in ("name", "adc", "channels", "acc", "gyr", "temp", "tick_hz"):
        if key not in doc:
            raise ProfileError(f"device profile {p} lacks field {key!r}")
    return doc


class _Analog:
    """The nine analog channels (in counts) on the truth grid, with window averages."""

    def __init__(self, t: np.ndarray, counts: np.ndarray):
        self.t = t
        self.counts = counts
        h = np.diff(t)[:, None]
        self.cum = np.concatenate([np.zeros((1, 9)), np.cumsum(0.5 * h * (counts[1:] + counts[:-1]), axis=0)])
        self.rate = 1.0 / (t[1] - t[0])

    def _lerp(self, x: np.ndarray, times: np.ndarray) -> np.ndarray:
        pos = np.clip((times - self.t[0]) * self.rate, 0.0, len(self.t) - 1.0)
        i0 = np.minimum(np.floor(pos).astype(np.int64), len(self.t) - 2)
        f = (pos - i0)[:, None]
        return x[i0] * (1.0 - f) + x[i0 + 1] * f

    def average(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(K,9) mean of every channel over [a_k, b_k] (instantaneous value where a == b)."""
        out = self._lerp(self.cum, b) - self._lerp(self.cum, a)
        width = (b - a)[:, None]
        inst = width[:, 0] <= 0
        out = np.divide(out, width, out=np.zeros_like(out), where=width > 0)
        if inst.any():
            out[inst] = self._lerp(self.counts, a[inst])
        return out

    def per_field(self, ws: np.ndarray, we: np.ndarray) -> np.ndarray:
        """(M,9): field k averaged over its own window (ws[:,k], we[:,k])."""
        out = np.empty(ws.shape)
        for k in range(9):
            out[:, k] = self.average(ws[:, k], we[:, k])[:, k]
        return out


def simulate(
    scenario: str | Motion,
    device: str | Path = "thesis-nelson2005",
    seed: int = 0,
    *,
    ideal: bool = False,
    noise: bool = True,
    tick_error_ppm: float | None = None,
    scenario_options: dict[str, Any] | None = None,
    timing: firmware.ThesisTiming | None = None,
) -> DeviceStream:
    """Simulate a device streaming `scenario` (a name from `SCENARIOS` or a `Motion`).

    `ideal=True`: the device equals its profile and its tick clock is exact (only noise,
    quantisation, saturation and timing remain). `noise=False`: no sensor noise.
    `tick_error_ppm`: the tick oscillator's frequency error (default: drawn, 1-σ 100 ppm for the
    thesis device, 20 ppm for the modern IMU; 0 when ideal). Same seed → identical stream.
    """
    if isinstance(scenario, Motion):
        if scenario_options:
            raise KinetrackError("scenario_options apply to a scenario name, not to a ready Motion")
        motion = scenario
    else:
        motion = make_scenario(scenario, seed=seed, **(scenario_options or {}))
    profile = load_profile_dict(device)
    sampling = profile.get("sampling", THESIS_SAMPLING)
    mode = sampling.get("mode")
    if mode not in DEFAULT_TICK_ERROR_PPM:
        raise ProfileError(f"device profile {profile['name']!r}: unknown sampling mode {mode!r}")
    spread = sensors.SPREADS.get(
        profile["name"], sensors.SPREADS["thesis-nelson2005" if mode == "thesis-c1" else "modern-imu"]
    )
    rng_dev, rng_noise, rng_time, rng_clock = (np.random.default_rng([seed, k]) for k in range(1, 5))
    bits = int(profile["adc"]["bits"])
    wire = wire_format(profile.get("wire_format", DEFAULT_FORMAT))

    thesis_timing = timing or firmware.ThesisTiming()
    if mode == "thesis-c1":
        bw = (
            firmware.noise_bandwidth_hz(spread.acc_bandwidth_hz, thesis_timing.integration_s),
            firmware.noise_bandwidth_hz(spread.gyr_bandwidth_hz, thesis_timing.integration_s),
        )
    else:
        bw = (
            firmware.noise_bandwidth_hz(spread.acc_bandwidth_hz, 0.0),
            firmware.noise_bandwidth_hz(spread.gyr_bandwidth_hz, 0.0),
        )
    sensor = sensors.draw(profile, spread, rng_dev, ideal=ideal, noise=noise, noise_bandwidth_hz=bw)

    t = motion.time_s
    temps = sensors.temperature_c(sensor, t)
    analog = _Analog(t, sensors.analog_counts(profile, sensor, motion.acc_m_s2, motion.gyr_rad_s, temps))

    if mode == "thesis-c1":
        sched = firmware.thesis_schedule(analog.average, float(t[-1]), bits, thesis_timing, rng_time)
        timing_doc = {"mode": mode, **asdict(thesis_timing)}
    else:
        rate_err = 0.0 if ideal else float(rng_clock.normal(0.0, sampling.get("rate_error_ppm", 300.0)))
        reg = firmware.RegularTiming(
            rate_hz=float(sampling["rate_hz"]), rate_error_ppm=rate_err, packet_bytes=wire.frame_bytes
        )
        sched = firmware.regular_schedule(float(t[-1]), reg, rng_time)
        timing_doc = {"mode": mode, **asdict(reg)}
    if len(sched.send_time_s) == 0:
        raise KinetrackError(f"scenario {motion.name!r} ({motion.duration_s:.3f} s) is too short for one packet")

    values = analog.per_field(sched.window_start_s, sched.window_end_s)
    values = values + sensors.noise_counts(profile, sensor, rng_noise, values.shape)
    native = int(sampling.get("native_bits", bits))
    if native > bits:  # the sensor's own resolution, then the 13-bit transport
        step = 2.0 ** (native - bits)
        values = np.floor(values * step + 0.5) / step
    data = sensors.quantise(values, bits)
    unmapped = sorted(set(range(9)) - {k for c in ("acc", "gyr", "temp") for k in profile["channels"][c]})
    data[:, unmapped] = int(profile["adc"]["mid_scale_counts"])

    tick_hz = float(profile["tick_hz"])
    if tick_error_ppm is None:
        tick_error_ppm = 0.0 if ideal else float(rng_clock.normal(0.0, DEFAULT_TICK_ERROR_PPM[mode]))
    phase = float(rng_clock.uniform(0.0, 1.0))
    reset_s = 0.5 * thesis_timing.boot_s if mode == "thesis-c1" else 0.01
    # The thesis firmware latches its tick when it starts sending; a framed IMU stamps each frame
    # with the device clock at the sample's data-ready (docs/wire-imu.md: "when the sample was
    # taken").
    latch_s = sched.send_time_s if wire.latched_at == "send" else sched.sample_time_s[:, 0]
    if wire.clock_bits is None:  # no device clock on the wire: the sample index
        unwrapped = np.arange(len(latch_s), dtype=np.int64)
        clock_bits, clock_dtype = 62, np.int64
    else:
        unwrapped = firmware.ticks_at(latch_s, tick_hz, tick_error_ppm, phase, reset_s)
        clock_bits = wire.clock_bits
        clock_dtype = np.uint16 if clock_bits <= 16 else np.uint32

    truth = sample(motion, sched.send_time_s)
    truth["time_s"] = sched.send_time_s.copy()
    temps_pkt = sensors.temperature_c(sensor, sched.send_time_s)
    truth["temp_c"] = temps_pkt
    g = profile["gyr"]
    dtemp = sensors.gyro_temperature_c(profile, temps_pkt) - g.get("temp_ref_c", 25.0)
    nominal_bias = (
        np.asarray(g["bias_counts"])
        + np.asarray(g.get("temp_bias_counts_per_c", [0.0] * 3)) * dtemp
        + np.asarray(g.get("temp_bias_counts_per_c2", [0.0] * 3)) * dtemp**2
    )
    true_bias = sensor.gyr_bias_counts + sensor.gyr_temp_counts_per_c * dtemp + sensor.gyr_temp_counts_per_c2 * dtemp**2
    truth["gyr_bias_rad_s"] = (
        (true_bias - nominal_bias) * g["counts_to_rad_s"] @ np.asarray(g.get("misalignment", np.eye(3))).T
    )

    params = {
        "true_profile": sensors.true_profile(profile, sensor),
        "sensor": sensor.to_json(),
        "ideal": ideal,
        "noise": noise,
        "clock": {
            "tick_hz_nominal": tick_hz,
            "tick_error_ppm": tick_error_ppm,
            "tick_phase": phase,
            "tick_reset_s": reset_s,
            "tick_bits": clock_bits,
            "latched_at": wire.latched_at,
        },
        "timing": timing_doc,
        "noise_bandwidth_hz": {"acc": bw[0], "gyr": bw[1]},
    }
    return DeviceStream(
        device=profile["name"],
        profile=profile,
        ticks=(unwrapped % (1 << clock_bits)).astype(clock_dtype),
        data=data,
        time_s=unwrapped / tick_hz,
        sample_time_s=sched.sample_time_s,
        send_time_s=sched.send_time_s,
        send_end_s=sched.send_end_s,
        truth=truth,
        params=params,
        events=[dict(e) for e in motion.events],
        motion=motion,
        seed=seed,
        wire_format=wire.name,
        seq=(np.arange(len(unwrapped)) % 65536).astype(np.uint16) if wire.sequence_counter else None,
        sensor_id=int(sampling.get("sensor_id", 0)),
        angle=None if wire.attitude_words is None else wire.attitude_words(truth["quat"]),
    )
