"""The one definition of each constant kinetrack's Python uses; where the Rust core has the
constant, it is re-exported from the core (so Python and the core cannot disagree).

- `GRAVITY_M_S2`: standard gravity (the core's `GRAVITY_M_S2`); a device at rest reads
  +`GRAVITY_M_S2` up (specific force), ranges given in g convert with it.
- `GAP_FACTOR`: an interval longer than this many typical intervals is a gap (frames lost, a
  disconnect), not jitter: the core's thesis decoder default (1.5, midway between one interval
  and two, so one lost frame is a gap). The recording's timing QC (`estimate.qc.TimingQC`)
  uses the same factor, so its `timing_gaps` and the decoder's `gaps` agree on a lost frame.
- `CLIP_THRESHOLD`: a sample is at the rails (clipped) when its magnitude reaches this fraction
  of the measurement range (`clipped`). 0.98, not 1: a saturated count, once calibrated
  (offset and scale corrections of a few per cent), lands near, not exactly at, the nominal range.
"""

from __future__ import annotations

import numpy as np

from . import _core

GRAVITY_M_S2: float = float(_core.GRAVITY_M_S2)
GAP_FACTOR: float = float(_core.GAP_FACTOR)
CLIP_THRESHOLD: float = 0.98


def clipped(x_si, range_si: float | None) -> np.ndarray:
    """(N, axes) bool: the samples at the rails of a sensor of range `range_si` (same unit);
    all False without a range. Reduce as needed: `.mean(axis=0)` the fraction per axis,
    `.any(axis=1).mean()` the fraction with any axis clipped, `.sum(axis=0)` the counts."""
    x = np.asarray(x_si, dtype=np.float64)
    if range_si is None:
        return np.zeros(x.shape, dtype=bool)
    return np.abs(x) >= CLIP_THRESHOLD * float(range_si)


# Lower-back sensor height of an adult (≈ 0.53 × body height of 1.75 m), assumed by the step
# model when neither the sensor's nor the person's height is known.
DEFAULT_SENSOR_HEIGHT_M: float = 0.93
