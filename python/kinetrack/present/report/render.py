"""Render the patient report: build the view (`view`), the Plotly specs (`plots`), fill the
Jinja2 template with autoescaping, copy plotly.js and its licence from the installed `plotly`
package beside the page (no CDN: the report works offline), and print a PDF with headless
Chromium when it is installed."""

from __future__ import annotations

import logging
import shutil
import subprocess
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from jinja2 import Environment, PackageLoader, select_autoescape

from ...analyse import sleep as sleep_mod
from ...analyse.activity import ActivityResult
from ...analyse.sleep import NIGHT_DICTIONARY, RHYTHM_DICTIONARY
from ...analyse.summary import DICTIONARY, VALID_DAY_WEAR_H
from . import plots, view
from .localtime import Clock

log = logging.getLogger(__name__)
ASSETS_DIR = "report_files"
HTML_FILE = "report.html"
PDF_FILE = "report.pdf"
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)
TREND_COLUMNS = [(c, label, unit) for c, label, unit, _, _ in view.HEADLINE]


def environment() -> Environment:
    env = Environment(
        loader=PackageLoader("kinetrack.present.report", "templates"),
        autoescape=select_autoescape(["html", "j2", "html.j2"], default=True, default_for_string=True),
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["plotjson"] = plots.to_script_json
    return env


def copy_plotly(out_dir: Path) -> Path:
    """plotly.min.js and its licence from the installed plotly package into `out_dir`."""
    import importlib.metadata as md

    import plotly

    src = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    out_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, out_dir / "plotly.min.js")
    dist = md.distribution("plotly")
    lic = [f for f in (dist.files or []) if "LICENSE" in f.name.upper()]
    text = (
        lic[0].read_text()
        if lic
        else "plotly.js is released under the MIT licence (https://github.com/plotly/plotly.js)."
    )
    (out_dir / "plotly-LICENSE.txt").write_text(f"plotly {dist.version}\n\n{text}")
    return out_dir / "plotly.min.js"


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def print_pdf(html_path: Path, pdf_path: Path, timeout_s: float = 120.0) -> str | None:
    """Print the page with headless Chromium; None on success, else the problem."""
    exe = chromium()
    if exe is None:
        return "chromium not installed"
    cmd = [
        exe,
        *CHROMIUM_FLAGS,
        "--no-pdf-header-footer",
        "--virtual-time-budget=10000",
        f"--print-to-pdf={pdf_path}",
        html_path.resolve().as_uri(),
    ]
    try:
        subprocess.run(cmd, capture_output=True, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired:
        return f"chromium did not print within {timeout_s:.0f} s"
    return None if pdf_path.exists() and pdf_path.stat().st_size > 0 else "chromium wrote no PDF"


def dictionary_rows() -> list[dict]:
    rows = [{"name": k, "unit": u, "definition": d} for k, (u, d) in DICTIONARY.items()]
    rows += [{"name": k, "unit": u, "definition": d} for k, (u, d) in view.EXTRA_DICTIONARY.items()]
    rows += [{"name": k, "unit": u, "definition": d} for k, (u, d) in NIGHT_DICTIONARY.items()]
    rows += [{"name": k, "unit": u, "definition": d} for k, (u, d) in RHYTHM_DICTIONARY.items()]
    return rows


def render_report(
    out_dir,
    result: ActivityResult,
    days: list[dict],
    person: dict,
    events: list[dict],
    alerts: list[dict],
    qc: dict | None = None,
    meta: dict | None = None,
    *,
    samples: tuple[np.ndarray, np.ndarray] | None = None,
    sleep_epochs: dict | None = None,
    clock: Clock | None = None,
    midnights_s=None,
    placement: str | None = "lower_back",
    title: str = "Activity report",
    patient_name: str = "",
    notes: str = "",
    exports: list[str] = (),
    pdf: bool = True,
    static_png: bool = True,
) -> dict:
    """Write report.html (+ report_files/, report.pdf) to `out_dir`; returns {"html", "pdf",
    "pdf_problem", "nights", "rhythm", "days", "headline"}. `days` must have been cut at the
    same local midnights (`midnights_s`; default: the clock's). Sleep needs `sleep_epochs`
    (`analyse.sleep.SleepEpochs(...).finish()`, which a streaming session fills block by block)
    or the `samples` (time_s, acc_m_s2) to compute them from; without either there are no
    nights."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    clock = clock or Clock()
    meta = dict(meta or {})
    t_all = np.concatenate([result.enmo["start_s"], result.posture["start_s"]])
    t0, t1 = (float(t_all.min()), float(t_all.max())) if len(t_all) else (0.0, 0.0)
    mids = np.asarray(midnights_s, float) if midnights_s is not None else clock.midnights(t0, t1)
    if midnights_s is None and not clock.known:
        from ...analyse.summary import day_starts

        mids = day_starts(result, clock.day_offset_s)
        days_base = int(round((mids[0] + clock.day_offset_s) / 86400.0))
    else:
        days_base = 0
    if sleep_epochs is None and samples is not None:
        sleep_epochs = sleep_mod.sleep_epochs(*samples)
    nights, rhythm = view.sleep_of(sleep_epochs, result, clock, placement)
    local_mids = mids  # day k starts at local_mids[k - days_base]
    rows = view.enrich_days([dict(d, day=d["day"] - days_base) for d in days], clock, local_mids, nights)
    for r, d in zip(rows, days):
        r["day"] = d["day"]
    head = view.headline(rows, alerts)
    labels = [r["date"] for r in rows]
    shift = lambda r: int(r["day"]) - days_base  # noqa: E731
    idx_rows = [dict(r, day=shift(r)) for r in rows]
    steps_m = view.hour_matrix(idx_rows, local_mids, clock, result.ic_time_s)
    worn_m = view.worn_hours(result, idx_rows, local_mids, clock)
    e = result.enmo
    w = ~np.asarray(e["nonwear"], bool)
    enmo_m = view.hour_matrix(idx_rows, local_mids, clock, e["start_s"][w], e["enmo_mg"][w], mean=True)
    steps_m = np.where(worn_m > 0, steps_m, np.nan)
    figs = {
        "steps_heat": plots.heatmap(steps_m, labels, "Steps per hour", "steps"),
        "enmo_heat": plots.heatmap(enmo_m, labels, "Mean activity (ENMO) per hour, worn time", "mg", "YlOrRd"),
        "trends": plots.trends(rows, TREND_COLUMNS) if len(rows) > 1 else None,
        "nights": plots.nights_plot(nights, clock) if nights else None,
    }
    timelines = []
    for r in idx_rows:
        k = r["day"]
        if not 0 <= k < len(local_mids) - 1:
            continue
        tl = view.timeline(result, local_mids[k], local_mids[k + 1], clock, events, alerts)
        valid = "valid" if r.get("valid_day") else f"invalid (wear {r['wear_h']:.1f} h < {VALID_DAY_WEAR_H:.0f} h)"
        timelines.append(
            {
                "date": r["date"],
                "valid": bool(r.get("valid_day")),
                "fig": plots.day_timeline(tl, f"{r['date']} — {valid}"),
                "tl": tl,
                "title": f"{r['date']} — {valid}",
            }
        )
    alert_rows = [
        {
            "when": clock.stamp(float(a["time_s"])),
            "rule": str(a.get("rule", "")),
            "severity": str(a.get("severity", "")),
            "message": str(a.get("message", "")),
        }
        for a in sorted(alerts, key=lambda a: float(a.get("time_s", 0.0)))
    ]
    event_rows = [
        {
            "when": clock.stamp(float(ev["time_s"])),
            "kind": str(ev.get("kind", "")),
            "probability": view.fmt(ev.get("probability", np.nan), 2),
        }
        for ev in sorted(events, key=lambda ev: float(ev.get("time_s", 0.0)))
    ]
    period = f"{rows[0]['date']} – {rows[-1]['date']}" if rows else "no data"
    daily_cols = [("date", "Date", "")] + list(view.DAILY_COLUMNS)
    daily_table = [
        {
            "valid": bool(r.get("valid_day")),
            "cells": [r["date"]] + [view.fmt_col(c, r.get(c)) for c, _, _ in view.DAILY_COLUMNS],
        }
        for r in rows
    ]
    full_cols = [k for k in rows[0] if k not in ("date",)] if rows else []
    full_table = [[r.get("date", "")] + [view.fmt_col(c, r.get(c)) for c in full_cols] for r in rows]
    rhythm_rows = [
        {"name": k, "value": view.fmt(rhythm.get(k), 2 if k in ("IS", "IV", "RA") else 1), "unit": u, "definition": d}
        for k, (u, d) in RHYTHM_DICTIONARY.items()
    ]
    qc_rows = [{"name": str(k), "value": str(v)} for k, v in (qc or {}).items()]
    assets = out / ASSETS_DIR
    copy_plotly(assets)
    pngs: dict[str, str] = {}
    if static_png and labels:
        from . import static

        pngs["steps_heat"] = static.heatmap_png(
            assets / "steps_heat.png", steps_m, labels, "Steps per hour", "steps", "YlGnBu"
        ).name
        pngs["enmo_heat"] = static.heatmap_png(
            assets / "enmo_heat.png", enmo_m, labels, "Mean ENMO per hour, worn time", "mg", "YlOrRd"
        ).name
        for i, t in enumerate(timelines):
            pngs[f"day{i}"] = static.timeline_png(assets / f"day{i}.png", t["tl"], t["title"]).name
    html_text = (
        environment()
        .get_template("report.html.j2")
        .render(
            title=title,
            patient_name=patient_name,
            notes=notes,
            meta={str(k): str(v) for k, v in meta.items()},
            period=period,
            zone=clock.zone_label,
            generated=datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            valid_rule=f"A day is valid with ≥ {VALID_DAY_WEAR_H:.0f} h of wear (GGIR's default); invalid days are shown but not averaged",
            head=head,
            figs=figs,
            timelines=timelines,
            alerts=alert_rows,
            events=event_rows,
            nights=view.night_rows(nights),
            rhythm=rhythm_rows,
            daily_cols=daily_cols,
            daily_table=daily_table,
            full_cols=["date"] + full_cols,
            full_table=full_table,
            dictionary=dictionary_rows(),
            qc=qc_rows,
            exports=list(exports),
            assets=ASSETS_DIR,
            pngs=pngs,
            person_valid=person.get("n_valid_days"),
        )
    )
    html_path = out / HTML_FILE
    html_path.write_text(html_text, encoding="utf-8")
    pdf_path, problem = None, "PDF not requested"
    if pdf:
        problem = print_pdf(html_path, out / PDF_FILE)
        pdf_path = None if problem else out / PDF_FILE
        if problem:
            log.info("report PDF: %s", problem)
    return {
        "html": html_path,
        "pdf": pdf_path,
        "pdf_problem": problem,
        "nights": nights,
        "rhythm": rhythm,
        "days": rows,
        "headline": head,
    }
