"""A report of simulated patient days in clock time (`sim.patient`): whole days from local
midnight, a baseline of normal days and a last day with a decline, nights in bed — so every
headline figure has a value, a night is shown and a change against baseline is visible. The
demo command calls `simulated_days_report`."""

from __future__ import annotations

import logging
from datetime import datetime
from pathlib import Path
from zoneinfo import ZoneInfo

import numpy as np

from ...analyse import rules
from ...analyse.activity import analyse_arrays
from ...analyse.report import fall_events
from ...analyse.summary import daily_summary, person_summary, write_tables
from .exports import write_exports
from .localtime import Clock
from .render import render_report

log = logging.getLogger(__name__)


def simulated_days(n_days: int = 5, seed: int = 3, rate_hz: float = 25.0, decline_day: int | None = None):
    """Samples of `n_days` planned days (the last one declining unless `decline_day` says
    otherwise): (time_s, acc, gyr, quat, plans)."""
    from ...sim.patient import plan_days, render_day

    decline_day = n_days - 1 if decline_day is None else decline_day
    plans = plan_days(
        n_days,
        seed=seed,
        decline_start_day=decline_day,
        decline_per_day=0.2,
        nonwear_day=1 if n_days > 2 else None,  # 2 h off the body at midday
        fall_day=decline_day,
    )
    parts = []
    for p in plans:
        log.info("simulating day %d of %d", p.day + 1, n_days)
        parts.append(render_day(p, rate_hz=rate_hz, seed=seed))
    cat = lambda k: np.concatenate([getattr(d, k) for d in parts])  # noqa: E731
    return cat("time_s"), cat("acc_m_s2"), cat("gyr_rad_s"), cat("quat"), plans


def simulated_days_report(
    out_dir,
    n_days: int = 5,
    tz: str = "Europe/Berlin",
    start_local: datetime = datetime(2026, 3, 2),
    seed: int = 3,
    rate_hz: float = 25.0,
    patient_name: str = "Simulated patient",
    pdf: bool = True,
    edf: bool = True,
) -> dict:
    """Simulate, analyse (true orientation, so the demo runs in seconds), run the fall
    detector and the shipped rules, and report."""
    out = Path(out_dir)
    t, acc, gyr, quat, plans = simulated_days(n_days, seed, rate_hz)
    clock = Clock(start_local.replace(tzinfo=ZoneInfo(tz)), tz)
    r = analyse_arrays(t, acc, gyr, quat)
    mids = clock.midnights(float(t[0]), float(t[-1]))
    days = daily_summary(r, midnights_s=mids)
    events, problem = fall_events(t, acc, gyr)
    alerts = [a.to_dict() for a in rules.run_rules(rules.default_rules(), rules.observations(r, events, days))]
    b = r.bouts
    bouts = [
        {k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in b.items()} for i in range(len(b["start_s"]))
    ]
    files = write_tables(out, days, person_summary(days), {"walking_bouts": bouts})
    more, missing = write_exports(
        out, days, bouts, alerts, events, clock, (t, acc, gyr) if edf else None, patient="demo-patient"
    )
    files += more
    rep = render_report(
        out,
        r,
        days,
        person_summary(days),
        events,
        alerts,
        qc={**({"falls": problem} if problem else {}), **{f"export {k}": v for k, v in missing.items()}},
        meta={"source": f"simulated ({n_days} days at {rate_hz:g} Hz, seed {seed})"},
        samples=(t, acc),
        clock=clock,
        midnights_s=mids,
        placement="lower_back",
        title="Activity report",
        patient_name=patient_name,
        exports=files,
        pdf=pdf,
    )
    rep["truth"] = [p.truth() for p in plans]
    rep["files"] = files
    return rep
