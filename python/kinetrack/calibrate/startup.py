"""Start-up calibration: gyro bias and initial "down" from the first seconds at rest.

The thesis averaged its first 1000 packets (C.3) and trusted them blindly; here the window is
tested for rest (gyro std, accelerometer std, |a| near g) by the core, and a window that is not
at rest is refused (or, with `strict=False`, used with a warning).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _core
from ..errors import KinetrackError
from .profile import Profile, load_profile


class CalibrationWarning(UserWarning):
    """A calibration that ran but should not be trusted (e.g. not at rest)."""


@dataclass(frozen=True)
class StartupResult:
    gyr_bias_rad_s: np.ndarray  # (3,) mean gyro over the window: its bias at rest
    gyr_std_rad_s: np.ndarray  # (3,)
    acc_mean_m_s2: np.ndarray  # (3,)
    acc_std_m_s2: np.ndarray  # (3,)
    acc_norm_m_s2: float
    down: np.ndarray  # (3,) unit gravity direction in the sensor frame (−acc_mean / |acc_mean|)
    quat: np.ndarray  # (4,) initial sensor→ENU orientation from gravity, heading zero
    at_rest: bool
    reasons: tuple[str, ...]  # why not at rest (empty when at rest)
    n: int  # samples used
    start_time_s: float
    window_s: float  # time spanned by the samples used
    limits: dict = field(default_factory=dict)

    def report(self) -> dict[str, Any]:
        return {
            "gyr_bias_rad_s": self.gyr_bias_rad_s,
            "gyr_std_rad_s": self.gyr_std_rad_s,
            "acc_mean_m_s2": self.acc_mean_m_s2,
            "acc_std_m_s2": self.acc_std_m_s2,
            "acc_norm_m_s2": self.acc_norm_m_s2,
            "at_rest": self.at_rest,
            "reasons": list(self.reasons),
            "n": self.n,
            "start_time_s": self.start_time_s,
            "window_s": self.window_s,
        }

    def apply_to(self, profile: Profile | str) -> Profile:
        """The profile (the one the window was calibrated with) with this gyro bias removed."""
        p = load_profile(profile)
        return p.with_gyro_bias(self.gyr_bias_rad_s).with_history("startup", **self.report())


def startup_calibration(
    time_s: Any,
    acc_m_s2: Any,
    gyr_rad_s: Any,
    window_s: float | None = None,
    *,
    strict: bool = True,
    gyr_std_max_rad_s: float | None = None,
    acc_std_max_m_s2: float | None = None,
    acc_norm_tol_m_s2: float | None = None,
) -> StartupResult:
    """Statistics of the first `window_s` seconds (default: the core's, 5 s).

    Raises `KinetrackError` when the window is not at rest; with `strict=False` it warns
    (`CalibrationWarning`) and returns the result with `at_rest=False`.
    """
    d = _core.calib_startup(
        time_s, acc_m_s2, gyr_rad_s, window_s, gyr_std_max_rad_s, acc_std_max_m_s2, acc_norm_tol_m_s2
    )
    t0 = float(np.asarray(time_s, dtype=np.float64)[0])
    result = StartupResult(
        gyr_bias_rad_s=d["gyr_mean_rad_s"],
        gyr_std_rad_s=d["gyr_std_rad_s"],
        acc_mean_m_s2=d["acc_mean_m_s2"],
        acc_std_m_s2=d["acc_std_m_s2"],
        acc_norm_m_s2=float(d["acc_norm_m_s2"]),
        down=d["down"],
        quat=d["quat"],
        at_rest=bool(d["at_rest"]),
        reasons=tuple(d["reasons"]),
        n=int(d["n"]),
        start_time_s=t0,
        window_s=float(d["window_s"]),
        limits=dict(d["limits"]),
    )
    if not result.at_rest:
        msg = f"start-up window {t0:.2f}–{t0 + result.window_s:.2f} s is not at rest: " + "; ".join(result.reasons)
        if strict:
            raise KinetrackError(msg + ". Keep the sensor still at the start, or use strict=False / --no-strict")
        warnings.warn(msg + "; the bias and 'down' from it are unreliable", CalibrationWarning, stacklevel=2)
    return result
