"""Running the orientation filters of the Rust core by name (the registry
`estimate.methods.ORIENTATION_METHODS`: the causal kinetrack filter (default), the offline
smoother, and the classic Mahony / Madgwick baselines). Each returns the same dict: quat (N,4)
sensor→ENU, gyr_bias_rad_s (N,3), rest (N,), inclination_std_rad (N,)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .methods import DEFAULT_CAUSAL_ORIENTATION, DEFAULT_OFFLINE_ORIENTATION, ORIENTATION_METHODS, orientation_method

METHODS = tuple(ORIENTATION_METHODS)
DEFAULT_CAUSAL = DEFAULT_CAUSAL_ORIENTATION
DEFAULT_OFFLINE = DEFAULT_OFFLINE_ORIENTATION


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
    time_s, acc_m_s2, gyr_rad_s, method: str = DEFAULT_CAUSAL, **params: Any
) -> dict[str, np.ndarray]:
    return orientation_method(method).run(time_s, acc_m_s2, gyr_rad_s, **params)
