"""Gyro temperature-bias calibration: bias(T) per axis from rest data over a temperature span.

Leave the sensor still while it warms up (or cools down). Rest samples are the core's static
segments; the core fits a polynomial per axis against the temperature sensor paired with that
gyro axis, and the coefficients are added to the profile's count-space bias model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _core
from ..errors import KinetrackError
from .profile import Profile, load_profile
from .six_position import find_static_poses


@dataclass(frozen=True)
class TemperatureResult:
    degree: int
    ref_c: float
    bias_rad_s: np.ndarray  # (3,) at ref_c
    slope_rad_s_per_c: np.ndarray  # (3,)
    curvature_rad_s_per_c2: np.ndarray  # (3,)
    residual_rms_rad_s: np.ndarray  # (3,) after the fit
    initial_rms_rad_s: np.ndarray  # (3,) of the rest gyro before the fit
    temp_min_c: np.ndarray
    temp_max_c: np.ndarray
    n: int  # rest samples used

    def report(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _temps3(temp_c: Any) -> np.ndarray:
    t = np.asarray(temp_c, dtype=np.float64)
    if t.ndim == 1:
        return np.repeat(t[:, None], 3, axis=1)
    return t


def fit_temperature(temp_c: Any, gyr_rad_s: Any, degree: int = 1, ref_c: float = 25.0) -> TemperatureResult:
    """Fit on rest samples only: temp_c (N,) or (N, 3), gyr_rad_s (N, 3)."""
    d = _core.calib_fit_temperature(_temps3(temp_c), gyr_rad_s, degree, ref_c)
    return TemperatureResult(
        degree=int(d["degree"]),
        ref_c=float(d["ref_c"]),
        bias_rad_s=d["bias_rad_s"],
        slope_rad_s_per_c=d["slope_rad_s_per_c"],
        curvature_rad_s_per_c2=d["curvature_rad_s_per_c2"],
        residual_rms_rad_s=d["residual_rms_rad_s"],
        initial_rms_rad_s=d["initial_rms_rad_s"],
        temp_min_c=d["temp_min_c"],
        temp_max_c=d["temp_max_c"],
        n=int(d["n"]),
    )


def temperature_calibration(
    profile: Profile | str,
    time_s: Any,
    acc_m_s2: Any,
    gyr_rad_s: Any,
    temp_c: Any,
    *,
    degree: int = 1,
    rest_only: bool = True,
    min_duration_s: float | None = None,
    name: str | None = None,
) -> Profile:
    """The profile with a gyro bias(T) model added, from data calibrated with `profile`.

    With `rest_only` (default) only samples inside static segments are used (found from
    `acc_m_s2` and `gyr_rad_s`); otherwise every sample must be at rest and `acc_m_s2` may be
    None. The fit report is the last `history` entry.
    """
    p = load_profile(profile)
    gyr = np.asarray(gyr_rad_s, dtype=np.float64)
    temps = _temps3(temp_c)
    if rest_only:
        if acc_m_s2 is None:
            raise TypeError("rest_only needs acc_m_s2 to find the rest segments")
        poses = find_static_poses(time_s, acc_m_s2, gyr, min_duration_s=min_duration_s)
        if len(poses) == 0:
            raise KinetrackError("no rest segment found: the temperature calibration needs the sensor still")
        keep = np.zeros(len(gyr), dtype=bool)
        for a, b in zip(poses.start, poses.stop):
            keep[a:b] = True
        gyr, temps = gyr[keep], temps[keep]
    fit = fit_temperature(temps, gyr, degree, float(p["gyr"]["temp_ref_c"]))
    out = p.with_gyro_bias(fit.bias_rad_s, fit.slope_rad_s_per_c, fit.curvature_rad_s_per_c2)
    out = out.with_history("temperature", **fit.report())
    return out.with_updates(name=name) if name else out
