"""A study of the baseline change detector (`analyse.baseline.detect_changes`) on simulated
multi-week patients: detection delay after an injected decline and false alarms on patients
without one.

The study runs on the simulated patients' daily values (`sim.patient.plan_days`: cadence and
gait speed vary 2–3 % from day to day; a decline lowers them by `decline_per_day` per day).
The per-day measurement error of the pipeline on such days is far below that variability
(tests/test_daily.py: cadence within 1 %), so the daily truth stands for the measured series.

    python -m kinetrack.evaluation.baseline_study [N_PATIENTS]
"""

from __future__ import annotations

import numpy as np

from ..analyse.baseline import detect_changes


def study(
    n_patients: int = 50,
    n_days: int = 112,
    decline_start_day: int = 56,
    decline_per_day: float = 0.005,
    metric: str = "gait_speed_m_s",
    seed: int = 0,
    **params,
) -> dict:
    """Detection delay (days after the decline starts, on declining patients) and false alarms
    (alarms per patient-year on the same patients before the decline and on stable patients)."""
    from ..sim.patient import plan_days

    delays, fa, fa_days = [], 0, 0
    for k in range(n_patients):
        for declining in (True, False):
            plans = plan_days(
                n_days,
                seed=seed * 100003 + 2 * k + declining,
                day_fraction=0.01,
                decline_start_day=decline_start_day if declining else None,
                decline_per_day=decline_per_day,
            )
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
    return {
        "detected_fraction": float(np.mean(np.isfinite(d))),
        "delay_days_median": float(np.nanmedian(d)) if np.isfinite(d).any() else float("nan"),
        "delay_days_p90": float(np.nanpercentile(d, 90)) if np.isfinite(d).any() else float("nan"),
        "false_alarms_per_patient_year": 365.0 * fa / fa_days,
        "decline_at_median_delay_pct": 100.0 * decline_per_day * float(np.nanmedian(d))
        if np.isfinite(d).any()
        else float("nan"),
    }


def pipeline_study(
    n_patients: int = 2,
    n_days: int = 84,
    decline_start_day: int = 42,
    decline_per_day: float = 0.005,
    metrics: tuple[str, ...] = ("cadence_30_avg", "ws_30_avg"),
    day_fraction: float = 0.05,
    rate_hz: float = 50.0,
    seed: int = 0,
    **params,
) -> dict:
    """`study`, but on daily values the pipeline measures: every day of each simulated patient
    is rendered to samples (`render_day`, modern-IMU noise), run through the orientation
    filter (`TrackEstimator`, state carried over the weeks) and the activity analyzer, and
    summarised (`daily_summary`); the change detector then reads the measured daily metrics.
    Days are compressed by `day_fraction` (walks by √fraction) to keep weeks affordable, so a
    day counts as valid when worn ≥ 16/24 of its compressed length. The same patients' daily
    truth is run alongside. Returns per metric: delays (days after the decline starts; NaN if
    missed) and false alarms (before the decline and on the stable patients, with the days
    monitored), for the measured and the true series, and the measurement error per day."""
    from ..analyse.activity import ActivityAnalyzer
    from ..analyse.summary import VALID_DAY_WEAR_H, daily_summary
    from ..estimate.pipeline import TrackEstimator, choose_method
    from ..sim.patient import plan_days, render_day

    truth_of = {
        "cadence_30_avg": "cadence_spm",
        "cadence_all_avg": "cadence_spm",
        "ws_30_avg": "gait_speed_m_s",
        "ws_all_avg": "gait_speed_m_s",
    }
    out: dict = {
        m: {
            "measured": {"delays_days": [], "false_alarms": 0, "monitored_days": 0},
            "truth": {"delays_days": [], "false_alarms": 0, "monitored_days": 0},
            "error_pct": [],
        }
        for m in metrics
    }
    baseline_days = int(params.get("baseline_days", 28))
    for k in range(n_patients):
        for declining in (True, False):
            pseed = seed * 100003 + 2 * k + declining
            plans = plan_days(
                n_days,
                seed=pseed,
                day_fraction=day_fraction,
                decline_start_day=decline_start_day if declining else None,
                decline_per_day=decline_per_day,
            )
            est = TrackEstimator(choose_method("lower_back", orientation="kinetrack"))
            an = ActivityAnalyzer()
            for p in plans:
                d = render_day(p, rate_hz=rate_hz, seed=pseed)
                an.add(d.time_s, d.acc_m_s2, d.gyr_rad_s, est.run(d.time_s, d.acc_m_s2, d.gyr_rad_s).quat)
            rows = {r["day"]: r for r in daily_summary(an.finish())}
            measured = []
            for p in plans:
                r = dict(rows.get(p.day, {"day": p.day}))
                r["valid_day"] = bool(r.get("wear_h", 0.0) >= VALID_DAY_WEAR_H * day_fraction)
                measured.append(r)
            truth = [p.truth() for p in plans]
            for m in metrics:
                tm = truth_of.get(m, m)
                for kind, series in (("measured", measured), ("truth", [{**t, m: t[tm]} for t in truth])):
                    alarm = detect_changes(series, {m: -1}, **params)[m]["alarm"]
                    days = np.flatnonzero(alarm)
                    o = out[m][kind]
                    if declining:
                        o["false_alarms"] += int(np.count_nonzero(days < decline_start_day))
                        o["monitored_days"] += decline_start_day - baseline_days
                        after = days[days >= decline_start_day]
                        o["delays_days"].append(float(after[0] - decline_start_day + 1) if len(after) else float("nan"))
                    else:
                        o["false_alarms"] += len(days)
                        o["monitored_days"] += n_days - baseline_days
                v = np.array([r.get(m, np.nan) for r in measured], float)
                tv = np.array([t[tm] for t in truth], float)
                out[m]["error_pct"] += list(100.0 * (v - tv) / tv)
    for m in metrics:
        e = np.asarray(out[m].pop("error_pct"))
        out[m]["error_pct_median"] = float(np.nanmedian(e)) if np.isfinite(e).any() else float("nan")
        out[m]["error_pct_p90_abs"] = float(np.nanpercentile(np.abs(e), 90)) if np.isfinite(e).any() else float("nan")
        out[m]["days_measured_fraction"] = float(np.mean(np.isfinite(e)))
    out["setup"] = {
        "n_patients_declining": n_patients,
        "n_patients_stable": n_patients,
        "n_days": n_days,
        "decline_start_day": decline_start_day,
        "decline_per_day": decline_per_day,
        "day_fraction": day_fraction,
        "rate_hz": rate_hz,
        "baseline_days": baseline_days,
    }
    return out


if __name__ == "__main__":  # python -m kinetrack.evaluation.baseline_study [N_PATIENTS]
    import json
    import sys
    import time

    t0 = time.perf_counter()
    res = pipeline_study(n_patients=int(sys.argv[1]) if len(sys.argv) > 1 else 2)
    res["setup"]["wall_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(res, indent=1))
