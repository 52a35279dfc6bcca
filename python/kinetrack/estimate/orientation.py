"""Choosing and running the orientation filters of the Rust core: the causal kinetrack filter
(default), the offline smoother, and the classic Mahony / Madgwick baselines. Each returns the
same dict: quat (N,4) sensor→ENU, gyr_bias_rad_s (N,3), rest (N,), inclination_std_rad (N,)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import _core

METHODS = ("kinetrack", "smoother", "mahony", "madgwick")
DEFAULT_CAUSAL = "kinetrack"
DEFAULT_OFFLINE = "smoother"


def device_params(
    acc_range_m_s2: float | None = None, gyr_range_rad_s: float | None = None, latency_s: float | None = None
) -> dict[str, Any]:
    """Kinetrack-filter parameters that come from the device (profile), not from tuning."""
    p: dict[str, Any] = {}
    if acc_range_m_s2 is not None:
        p["acc_range_m_s2"] = float(acc_range_m_s2)
    if gyr_range_rad_s is not None:
        p["gyr_range_rad_s"] = float(gyr_range_rad_s)
    if latency_s is not None:
        p["latency_s"] = float(latency_s)
    return p


def estimate_orientation(
    time_s, gyr_rad_s, acc_m_s2, method: str = DEFAULT_CAUSAL, **params: Any
) -> dict[str, np.ndarray]:
    if method == "kinetrack":
        return _core.KinetrackFilter(**params).run(time_s, gyr_rad_s, acc_m_s2)
    if method == "smoother":
        return _core.smooth_orientation(time_s, gyr_rad_s, acc_m_s2, **params)
    if method == "mahony":
        return _core.MahonyFilter(**params).run(time_s, gyr_rad_s, acc_m_s2)
    if method == "madgwick":
        return _core.MadgwickFilter(**params).run(time_s, gyr_rad_s, acc_m_s2)
    from ..errors import KinetrackError

    raise KinetrackError(f"unknown orientation method {method!r}; known: {', '.join(METHODS)}")
