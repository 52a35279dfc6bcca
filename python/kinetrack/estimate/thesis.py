"""Running the thesis attitude filter (Nelson 2005) of the Rust core.

``variant="fixed"`` (default) is the thesis filter with its faults corrected; ``"published"``
reproduces ``process_data.m`` as printed. See ``docs/thesis-filter.md``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _core
from .methods import THESIS_VARIANTS

VARIANTS = THESIS_VARIANTS  # estimate.methods


@dataclass(frozen=True)
class ThesisResult:
    """Per-sample outputs: quaternions sensor→ENU [w,x,y,z] and earth-frame (ENU) vectors."""

    quat: np.ndarray  # (N, 4)
    gyr_bias_rad_s: np.ndarray  # (N, 3)
    rest: np.ndarray  # (N,) bool
    vel_m_s: np.ndarray  # (N, 3)
    pos_m: np.ndarray  # (N, 3)
    acc_earth_free_m_s2: np.ndarray  # (N, 3)


def run_thesis_filter(time_s, acc_m_s2, gyr_rad_s, variant: str = "fixed", **params: Any) -> ThesisResult:
    """One run of ``ThesisFilter(variant, **params)`` over a recording (calibrated SI input)."""
    out = _core.ThesisFilter(variant, **params).run(time_s, acc_m_s2, gyr_rad_s)
    return ThesisResult(**out)
