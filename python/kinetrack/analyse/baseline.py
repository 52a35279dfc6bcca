"""Change against the patient's own baseline over weeks: the core's CUSUM (`ChangeDetector`)
per daily metric, and a study of its behaviour on simulated multi-week patients — detection
delay after an injected decline and false alarms on patients without one.

The study runs on the simulated patients' daily values (`sim.patient.plan_days`: cadence and
gait speed vary 2–3 % from day to day; a decline lowers them by `decline_per_day` per day).
The per-day measurement error of the pipeline on such days is far below that variability
(tests/test_daily.py: cadence within 1 %), so the daily truth stands for the measured series."""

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


def study(n_patients: int = 50, n_days: int = 112, decline_start_day: int = 56,
          decline_per_day: float = 0.005, metric: str = "gait_speed_m_s", seed: int = 0, **params) -> dict:
    """Detection delay (days after the decline starts, on declining patients) and false alarms
    (alarms per patient-year on the same patients before the decline and on stable patients)."""
    from ..sim.patient import plan_days

    delays, fa, fa_days = [], 0, 0
    for k in range(n_patients):
        for declining in (True, False):
            plans = plan_days(n_days, seed=seed * 100003 + 2 * k + declining, day_fraction=0.01,
                              decline_start_day=decline_start_day if declining else None,
                              decline_per_day=decline_per_day)
            vals = [p.truth() for p in plans]
            alarm = detect_changes(vals, {metric: -1}, **params)[metric]["alarm"]
            days = np.flatnonzero(alarm)
            if declining:
                before = days[days < decline_start_day]
                after = days[days >= decline_start_day]
                fa += len(before)
                fa_days += decline_start_day
                delays.append(float(after[0] - decline_start_day + 1) if len(after) else np.nan)
            else:
                fa += len(days)
                fa_days += n_days
    d = np.asarray(delays)
    return {"detected_fraction": float(np.mean(np.isfinite(d))),
            "delay_days_median": float(np.nanmedian(d)) if np.isfinite(d).any() else float("nan"),
            "delay_days_p90": float(np.nanpercentile(d, 90)) if np.isfinite(d).any() else float("nan"),
            "false_alarms_per_patient_year": 365.0 * fa / fa_days,
            "decline_at_median_delay_pct": 100.0 * decline_per_day * float(np.nanmedian(d)) if np.isfinite(d).any() else float("nan")}
