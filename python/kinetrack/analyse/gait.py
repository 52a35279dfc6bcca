"""Gait from a trunk / lower-back sensor: initial contacts (Rust core), then bouts and their
parameters. Python only orchestrates: orientation if none is given, then the core."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import _core


def initial_contacts(time_s, acc_m_s2, gyr_rad_s, quat=None, **params: Any) -> np.ndarray:
    """Sample indices of initial contacts. `quat` (sensor→ENU) defaults to the kinetrack
    filter's estimate from the same samples."""
    time_s = np.asarray(time_s, dtype=np.float64)
    if quat is None:
        from ..estimate.orientation import estimate_orientation

        quat = estimate_orientation(time_s, gyr_rad_s, acc_m_s2)["quat"]
    return _core.detect_initial_contacts(time_s, acc_m_s2, gyr_rad_s, quat, **params)
