"""From calibrated arrays to the report directory: orientation (if not given), activity
analysis, fall events (the fall detector of `analyse.falls`), daily and per-person summaries,
screening rules, tables (CSV + Parquet) with the data dictionary, and the HTML report."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from . import rules as rules_mod
from .activity import analyse_arrays
from .summary import daily_summary, person_summary, write_tables


def fall_events(time_s, acc_m_s2, gyr_rad_s) -> tuple[list[dict], str | None]:
    """Fall / long-lie events of the shipped detector; (events, problem) — a missing model is
    reported, not fatal (the rest of the report does not depend on it)."""
    try:
        from .falls import detect_falls

        return [dict(e) for e in detect_falls(time_s, acc_m_s2, gyr_rad_s).events], None
    except Exception as exc:  # noqa: BLE001 - any failure of the optional stage is reported
        return [], f"fall detection unavailable: {exc}"


GAP_RESTART_S = 5.0


def orientation_by_segment(time_s, gyr_rad_s, acc_m_s2, gap_s: float = GAP_RESTART_S) -> np.ndarray:
    """Orientation restarted after every gap longer than `gap_s` (device off, out of range):
    nothing is known of the rotation during a gap, so the filter starts again from gravity
    rather than integrating the gyro over it."""
    from ..estimate.orientation import estimate_orientation

    cuts = np.flatnonzero(np.diff(time_s) > gap_s) + 1
    bounds = np.r_[0, cuts, len(time_s)]
    parts = [
        estimate_orientation(time_s[a:b], gyr_rad_s[a:b], acc_m_s2[a:b])["quat"]
        for a, b in zip(bounds[:-1], bounds[1:])
        if b > a
    ]
    return np.concatenate(parts)


def clip_fractions(acc_m_s2, gyr_rad_s, acc_range_m_s2: float | None, gyr_range_rad_s: float | None) -> dict:
    out = {}
    for name, x, r in (("acc", acc_m_s2, acc_range_m_s2), ("gyr", gyr_rad_s, gyr_range_rad_s)):
        if r:
            for i, ax in enumerate("xyz"):
                out[f"clip_fraction_{name}_{ax}"] = float(np.mean(np.abs(x[:, i]) >= 0.999 * r))
    return out


def build_report(
    out_dir,
    time_s,
    acc_m_s2,
    gyr_rad_s,
    quat=None,
    title: str = "kinetrack report",
    upright_axis=(0.0, 0.0, 1.0),
    qc: dict | None = None,
    day_offset_s: float = 0.0,
    with_falls: bool = True,
    html_report: bool = True,
    acc_range_m_s2: float | None = None,
) -> dict[str, Any]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    if quat is None:
        quat = orientation_by_segment(time_s, gyr_rad_s, acc_m_s2)
    timings["orientation_s"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    result = analyse_arrays(time_s, acc_m_s2, gyr_rad_s, quat, upright_axis=upright_axis, acc_range_m_s2=acc_range_m_s2)
    timings["activity_s"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    events, problem = fall_events(time_s, acc_m_s2, gyr_rad_s) if with_falls else ([], "fall detection skipped")
    timings["falls_s"] = time.perf_counter() - t1
    days = daily_summary(result, day_offset_s)
    person = person_summary(days)
    alerts = [
        a.to_dict()
        for a in rules_mod.run_rules(rules_mod.default_rules(), rules_mod.observations(result, events, days))
    ]
    qc = dict(qc or {})
    if problem:
        qc["falls"] = problem
    bouts = [
        {k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in result.bouts.items()}
        for i in range(len(result.bouts["start_s"]))
    ]
    tr = result.transitions
    transitions = [
        {"start_s": float(a), "end_s": float(b), "from": int(f), "to": int(t)}
        for a, b, f, t in zip(tr["start_s"], tr["end_s"], tr["from"], tr["to"])
    ]
    ev_rows = [
        {"kind": str(e.get("kind")), "time_s": float(e["time_s"]), "probability": float(e.get("probability", np.nan))}
        for e in events
    ]
    files = write_tables(
        out,
        days,
        person,
        {
            "walking_bouts": bouts,
            "transitions": transitions,
            "events": ev_rows,
            "alerts": [{k: (json.dumps(v) if isinstance(v, dict) else v) for k, v in a.items()} for a in alerts],
        },
    )
    if html_report:
        from ..present.daily import write_html

        write_html(out / "report.html", result, days, person, events, alerts, title, qc, day_offset_s)
        files.append("report.html")
    timings["total_s"] = time.perf_counter() - t0
    (out / "analysis.json").write_text(
        json.dumps({"qc": qc, "timings": timings, "params": result.params, "files": files}, indent=1, default=str)
    )
    return {
        "result": result,
        "days": days,
        "person": person,
        "events": events,
        "alerts": alerts,
        "files": files,
        "qc": qc,
        "timings": timings,
    }
