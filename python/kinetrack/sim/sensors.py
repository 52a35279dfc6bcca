"""Analog sensor models: true specific force, rate and temperature → ADC counts.

The device *as built* differs from its profile (bias, scale, misalignment, temperature drift of
the gyro bias, temperature-sensor offset); these non-idealities are drawn from a seeded
generator and recorded, and `true_profile()` writes them in the profile's own conversion model
(see `crates/kinetrack-core/src/calib/profile.rs`), so that the true profile decodes noise-free
counts back to the truth exactly. With `ideal=True` the device equals its profile.

Conversion model inverted here (per axis i, u = the sensor's own axes in g):
    u_i = ((c_i − mid)·counts_to_g + offset_g_i) / scale_i,  acc = M_acc · u · g0
    v_i = (c_i − b_i(T_i))·counts_to_rad_s,                   gyr = M_gyr · v
    b_i(T) = bias_i + k1_i (T − T_ref) + k2_i (T − T_ref)²,   T = ref_c + (c − counts_at_ref)/counts_per_c
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass

import numpy as np

from .motion import GRAVITY_M_S2

DEG = np.pi / 180.0


@dataclass(frozen=True)
class Spread:
    """How far a real device of this kind departs from its profile (1-σ, seeded draws)."""

    acc_offset_g: float
    acc_scale_rel: float
    acc_misalign_rad: float
    gyr_bias_counts: float
    gyr_scale_rel: float
    gyr_misalign_rad: float
    gyr_temp_counts_per_c: float
    gyr_temp_counts_per_c2: float
    temp_offset_c: float
    temp_slope_rel: float
    ambient_c: float  # mean ambient temperature at power-on
    warmup_c: float  # self-heating / body-heat rise, reached with time constant warmup_tau_s
    warmup_tau_s: float
    acc_bandwidth_hz: float  # analog or digital low-pass before sampling (sets the noise)
    gyr_bandwidth_hz: float
    temp_noise_c: float


SPREADS = {
    # ADXL203 / ADXRS150 on hand-built boards: the profile's constants are nominal.
    "thesis-nelson2005": Spread(
        acc_offset_g=0.015,
        acc_scale_rel=0.01,
        acc_misalign_rad=0.5 * DEG,
        gyr_bias_counts=30.0,
        gyr_scale_rel=0.015,
        gyr_misalign_rad=0.5 * DEG,
        gyr_temp_counts_per_c=1.5,
        gyr_temp_counts_per_c2=0.03,
        temp_offset_c=1.0,
        temp_slope_rel=0.03,
        ambient_c=24.0,
        warmup_c=6.0,
        warmup_tau_s=900.0,
        acc_bandwidth_hz=50.0,
        gyr_bandwidth_hz=40.0,
        temp_noise_c=0.05,
    ),
    # A factory-trimmed MEMS IMU. Gyro counts are its native 16-bit ones (2000/32768 °/s):
    # null 2.4 counts ≈ 0.15 °/s, drift 0.16 counts/°C ≈ 0.01 °/s/°C.
    "modern-imu": Spread(
        acc_offset_g=0.005,
        acc_scale_rel=0.003,
        acc_misalign_rad=0.1 * DEG,
        gyr_bias_counts=2.4,
        gyr_scale_rel=0.003,
        gyr_misalign_rad=0.1 * DEG,
        gyr_temp_counts_per_c=0.16,
        gyr_temp_counts_per_c2=0.0,
        temp_offset_c=0.5,
        temp_slope_rel=0.01,
        ambient_c=24.0,
        warmup_c=4.0,
        warmup_tau_s=600.0,
        acc_bandwidth_hz=80.0,
        gyr_bandwidth_hz=80.0,
        temp_noise_c=0.02,
    ),
}


@dataclass
class Sensor:
    """The device as built (all arrays per axis x, y, z of the profile's channel map)."""

    acc_offset_g: np.ndarray  # added to u (the profile's offset_g is subtracted)
    acc_gain: np.ndarray  # (3,3): u_true = acc_gain @ f_g (scale error and misalignment)
    gyr_bias_counts: np.ndarray
    gyr_temp_counts_per_c: np.ndarray
    gyr_temp_counts_per_c2: np.ndarray
    gyr_gain: np.ndarray  # (3,3): v_true = gyr_gain @ ω
    temp_offset_c: float  # every temperature channel reads T + offset (shared supply/reference)
    temp_counts_per_c: float
    ambient_c: float
    warmup_c: np.ndarray  # per temperature channel
    warmup_tau_s: float
    acc_noise_g: float  # 1-σ per sample, before quantisation
    gyr_noise_rad_s: float
    temp_noise_c: float

    def to_json(self) -> dict:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in asdict(self).items()}


def _small_rotation_gain(rng, scale_rel, misalign_rad) -> np.ndarray:
    """diag(1+ε) · (I + S) with S a small off-diagonal cross-axis matrix."""
    s = rng.normal(0.0, misalign_rad, (3, 3))
    np.fill_diagonal(s, 0.0)
    return np.diag(1.0 + rng.normal(0.0, scale_rel, 3)) @ (np.eye(3) + s)


def draw(
    profile: dict,
    spread: Spread,
    rng: np.random.Generator,
    ideal: bool,
    noise: bool,
    noise_bandwidth_hz: tuple[float, float],
) -> Sensor:
    """Draw a device. `noise_bandwidth_hz` = equivalent noise bandwidth of (acc, gyr) sampling."""
    n_temp = len(profile["channels"]["temp"])
    z3 = np.zeros(3)
    if ideal:
        acc_off, acc_gain = z3.copy(), np.eye(3)
        g_bias, g_k1, g_k2, g_gain = z3.copy(), z3.copy(), z3.copy(), np.eye(3)
        t_off, t_slope = 0.0, 1.0
    else:
        acc_off = rng.normal(0.0, spread.acc_offset_g, 3)
        acc_gain = _small_rotation_gain(rng, spread.acc_scale_rel, spread.acc_misalign_rad)
        g_bias = rng.normal(0.0, spread.gyr_bias_counts, 3)
        g_k1 = rng.normal(0.0, spread.gyr_temp_counts_per_c, 3)
        g_k2 = rng.normal(0.0, spread.gyr_temp_counts_per_c2, 3)
        g_gain = _small_rotation_gain(rng, spread.gyr_scale_rel, spread.gyr_misalign_rad)
        t_off = float(rng.normal(0.0, spread.temp_offset_c))
        t_slope = float(1.0 + rng.normal(0.0, spread.temp_slope_rel))
    tc = profile["temp"]
    acc_bw, gyr_bw = noise_bandwidth_hz
    acc_nd = profile["acc"].get("noise_density_ug_sqrt_hz", 0.0) * 1e-6
    gyr_nd = profile["gyr"].get("noise_density_deg_s_sqrt_hz", 0.0) * DEG
    return Sensor(
        acc_offset_g=acc_off,
        acc_gain=acc_gain,
        gyr_bias_counts=np.asarray(profile["gyr"]["bias_counts"], float) + g_bias,
        gyr_temp_counts_per_c=np.asarray(profile["gyr"].get("temp_bias_counts_per_c", z3), float) + g_k1,
        gyr_temp_counts_per_c2=np.asarray(profile["gyr"].get("temp_bias_counts_per_c2", z3), float) + g_k2,
        gyr_gain=g_gain,
        temp_offset_c=t_off,
        temp_counts_per_c=tc["counts_per_c"] * t_slope,
        ambient_c=float(spread.ambient_c + (0.0 if ideal else rng.normal(0.0, 1.0))),
        warmup_c=spread.warmup_c * (1.0 + (np.zeros(n_temp) if ideal else rng.normal(0.0, 0.1, n_temp))),
        warmup_tau_s=spread.warmup_tau_s,
        acc_noise_g=acc_nd * np.sqrt(acc_bw) if noise else 0.0,
        gyr_noise_rad_s=gyr_nd * np.sqrt(gyr_bw) if noise else 0.0,
        temp_noise_c=spread.temp_noise_c if noise else 0.0,
    )


def temperature_c(s: Sensor, t: np.ndarray) -> np.ndarray:
    """(N, n_temp) true temperature of each sensor: ambient plus a first-order warm-up."""
    rise = 1.0 - np.exp(-np.asarray(t, float)[:, None] / s.warmup_tau_s)
    return s.ambient_c + s.warmup_c[None, :] * rise


def gyro_temperature_c(profile: dict, temps_c: np.ndarray) -> np.ndarray:
    """(N,3) temperature that drives each gyro axis's bias (one shared sensor or one per axis)."""
    return np.repeat(temps_c, 3, axis=1) if temps_c.shape[1] == 1 else temps_c


def analog_counts(
    profile: dict, s: Sensor, acc_m_s2: np.ndarray, gyr_rad_s: np.ndarray, temps_c: np.ndarray
) -> np.ndarray:
    """(N,9) noise-free counts as real numbers (before averaging, noise, rounding, ADC clip).

    Sensor saturation is applied here, in the sensor's own units: |u| ≤ acc.range_g and
    |v| ≤ gyr.range_rad_s, as the analog output of a saturated sensor.
    """
    mid = profile["adc"]["mid_scale_counts"]
    a, g, tc, ch = profile["acc"], profile["gyr"], profile["temp"], profile["channels"]
    out = np.full((len(acc_m_s2), 9), mid, dtype=float)

    u = acc_m_s2 @ s.acc_gain.T / GRAVITY_M_S2 + s.acc_offset_g
    u = np.clip(u, -a["range_g"], a["range_g"])
    for i, k in enumerate(ch["acc"]):
        # the profile decodes u = ((c − mid)·k + off)/scale, so c = mid + (u·scale − off)/k
        out[:, k] = mid + (u[:, i] * a["scale"][i] - a["offset_g"][i]) / a["counts_to_g"]

    v = np.clip(gyr_rad_s @ s.gyr_gain.T, -g["range_rad_s"], g["range_rad_s"])
    dt = gyro_temperature_c(profile, temps_c) - g.get("temp_ref_c", 25.0)
    bias = s.gyr_bias_counts + s.gyr_temp_counts_per_c * dt + s.gyr_temp_counts_per_c2 * dt**2
    for i, k in enumerate(ch["gyr"]):
        out[:, k] = bias[:, i] + v[:, i] / g["counts_to_rad_s"]

    for i, k in enumerate(ch["temp"]):
        out[:, k] = tc["counts_at_ref"] + (temps_c[:, i] + s.temp_offset_c - tc["ref_c"]) * s.temp_counts_per_c
    return out


def noise_counts(profile: dict, s: Sensor, rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """(M,9) white noise in counts, independent per sample and channel."""
    a, g, ch = profile["acc"], profile["gyr"], profile["channels"]
    sigma = np.zeros(9)
    for i, k in enumerate(ch["acc"]):
        sigma[k] = s.acc_noise_g * abs(a["scale"][i] / a["counts_to_g"])
    for k in ch["gyr"]:
        sigma[k] = s.gyr_noise_rad_s / abs(g["counts_to_rad_s"])
    for i, k in enumerate(ch["temp"]):
        sigma[k] = s.temp_noise_c * abs(s.temp_counts_per_c)
    return rng.standard_normal(shape) * sigma


def quantise(counts: np.ndarray, bits: int) -> np.ndarray:
    """Round to the nearest code and clip to the ADC's 0 .. 2^bits − 1."""
    return np.clip(np.floor(counts + 0.5), 0, 2**bits - 1).astype(np.uint16)


def true_profile(profile: dict, s: Sensor) -> dict:
    """The profile this device really has: decodes noise-free, unsaturated counts to the truth.

    u_true = G f + o  ⇒  f = G⁻¹ (u_nominal − o); with the per-axis form kept:
    offset' = offset − scale·o, misalignment' = G⁻¹ (scale unchanged).
    """
    p = copy.deepcopy(profile)
    p["name"] = profile["name"] + "-true"
    p["description"] = "simulator ground truth: the simulated device's actual conversion"
    a, g = p["acc"], p["gyr"]
    a["offset_g"] = (np.asarray(a["offset_g"]) - np.asarray(a["scale"]) * s.acc_offset_g).tolist()
    a["misalignment"] = np.linalg.inv(s.acc_gain).tolist()
    g["bias_counts"] = s.gyr_bias_counts.tolist()
    g["temp_bias_counts_per_c"] = s.gyr_temp_counts_per_c.tolist()
    g["temp_bias_counts_per_c2"] = s.gyr_temp_counts_per_c2.tolist()
    g["misalignment"] = np.linalg.inv(s.gyr_gain).tolist()
    tc = p["temp"]
    tc["counts_per_c"] = float(s.temp_counts_per_c)
    tc["counts_at_ref"] = float(tc["counts_at_ref"] + s.temp_offset_c * s.temp_counts_per_c)
    return p
