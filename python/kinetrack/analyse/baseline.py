"""Change against the patient's own baseline over weeks: the core's CUSUM (`ChangeDetector`)
per daily metric. Its behaviour on simulated multi-week patients is studied in
`kinetrack.evaluation.baseline_study`."""

from __future__ import annotations

import numpy as np

from .. import _core


def detect_changes(daily: list[dict], metrics: dict[str, int], **params) -> dict[str, dict[str, np.ndarray]]:
    """metric -> direction (-1 decline, +1 increase); returns per metric {z, cusum, alarm}.
    Invalid days (valid_day False) count as missing."""
    out = {}
    for m, direction in metrics.items():
        vals = np.array([d.get(m, np.nan) if d.get("valid_day", True) else np.nan for d in daily], float)
        out[m] = _core.ChangeDetector(direction=direction, **params).run(vals)
    return out
