"""The HTML report of an analysed recording: a day timeline per day (posture, activity
intensity, walking bouts, events and alerts), weekly trends of the daily summary, and the
tables with their data dictionary. Figures are drawn with matplotlib's object API on the Agg
canvas and embedded as PNG, so the report is one self-contained file."""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path

import numpy as np

from ..analyse.activity import ActivityResult
from ..analyse.summary import DAY_S, DICTIONARY

POSTURE_COLORS = ("tab:purple", "tab:orange", "tab:green", "tab:red", "lightgrey")
POSTURE_LABELS = ("lying", "sitting", "standing", "upright moving", "transition")


def _png(fig) -> str:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode()


SHORT_SPAN_H = 3.0


def day_timeline(
    r: ActivityResult, day: int, events: list[dict] = (), alerts: list[dict] = (), day_offset_s: float = 0.0
):
    """Figure of one day: posture band, ENMO (mg), walking bouts, events. Returns the figure
    and what it drew (for tests)."""
    from matplotlib.figure import Figure

    t0 = day * DAY_S - day_offset_s
    fig = Figure(figsize=(11, 3.2))
    ax_p, ax_e = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [1, 2]})
    p = r.posture
    m = (p["start_s"] >= t0) & (p["start_s"] < t0 + DAY_S)
    hours = (p["start_s"][m] - t0) / 3600.0
    drawn = {"posture_epochs": int(m.sum()), "bouts": 0, "events": 0}
    # One bar per run of equal posture (a day has 86 400 epochs, a few hundred runs).
    code = np.where(p["nonwear"][m], -1, p["posture"][m])
    starts = np.flatnonzero(np.r_[True, (np.diff(code) != 0) | (np.diff(hours) > 1.5 / 3600.0)])
    ends = np.r_[starts[1:], len(code)]
    for c, color, label in [*zip(range(5), POSTURE_COLORS, POSTURE_LABELS), (-1, "black", "non-wear")]:
        spans = [(hours[a], hours[b - 1] - hours[a] + 1.0 / 3600.0) for a, b in zip(starts, ends) if code[a] == c]
        if spans:
            ax_p.broken_barh(spans, (0, 1), facecolors=color, label=label)
    ax_p.set_yticks([])
    ax_p.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    e = r.enmo
    me = (e["start_s"] >= t0) & (e["start_s"] < t0 + DAY_S)
    ax_e.plot((e["start_s"][me] - t0) / 3600.0, e["enmo_mg"][me], lw=0.5, color="tab:blue")
    b = r.bouts
    for s, z in zip(b["start_s"], b["end_s"]):
        if t0 <= s < t0 + DAY_S:
            ax_e.axvspan((s - t0) / 3600.0, (z - t0) / 3600.0, color="tab:green", alpha=0.3)
            drawn["bouts"] += 1
    for ev in list(events) + list(alerts):
        ts = float(ev["time_s"])
        if t0 <= ts < t0 + DAY_S:
            ax_e.axvline((ts - t0) / 3600.0, color="red", lw=1.0)
            ax_e.annotate(
                str(ev.get("kind") or ev.get("rule")),
                ((ts - t0) / 3600.0, ax_e.get_ylim()[1] * 0.9),
                fontsize=7,
                color="red",
            )
            drawn["events"] += 1
    ax_e.set_ylabel("ENMO (mg)")
    ax_e.set_xlabel("hour of day")
    # A whole day on the clock; a recording spanning less than SHORT_SPAN_H of it (a short
    # session, a compressed simulated day) over its own span, or it would be a sliver.
    span = (float(hours.min()), float(hours.max()) + 1.0 / 3600.0) if len(hours) else (0.0, 24.0)
    if span[1] - span[0] < SHORT_SPAN_H:
        ax_e.set_xlim(*span)
        drawn["xlim_h"] = span
    else:
        ax_e.set_xlim(0, 24)
        drawn["xlim_h"] = (0.0, 24.0)
    fig.suptitle(f"day {day}: posture, activity, walking bouts (green), events (red)", fontsize=9)
    return fig, drawn


def trends(days: list[dict], columns=("steps", "walking_min", "cadence_30_avg", "lying_h", "night_enmo_mg")):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 1.6 * len(columns)))
    axes = fig.subplots(len(columns), 1, sharex=True)
    d = [row["day"] for row in days]
    for ax, c in zip(np.atleast_1d(axes), columns):
        ax.plot(d, [row.get(c, np.nan) for row in days], "o-", ms=3)
        ax.set_ylabel(f"{c}\n({DICTIONARY.get(c, ('', ''))[0]})", fontsize=7)
    np.atleast_1d(axes)[-1].set_xlabel("day")
    return fig


def _table(rows: list[dict], columns: list[str] | None = None) -> str:
    if not rows:
        return "<p>none</p>"
    cols = columns or list(rows[0])
    fmt = lambda v: f"{v:.3g}" if isinstance(v, float) else html.escape(str(v))  # noqa: E731
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{fmt(r.get(c, ''))}</td>" for c in cols) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def write_html(
    path,
    r: ActivityResult,
    days: list[dict],
    person: dict,
    events: list[dict],
    alerts: list[dict],
    title: str,
    qc: dict | None = None,
    day_offset_s: float = 0.0,
) -> Path:
    parts = [
        f"<html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>"
        "body{font-family:sans-serif;margin:1em} table{border-collapse:collapse;font-size:11px}"
        "td,th{border:1px solid #ccc;padding:2px 4px}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
    ]
    if qc:
        parts.append("<h2>Quality</h2>" + _table([qc]))
    parts.append(
        "<h2>Alerts</h2>" + _table(alerts, ["rule", "time_s", "severity", "message"])
        if alerts
        else "<h2>Alerts</h2><p>none</p>"
    )
    parts.append("<h2>Per person (valid days)</h2>" + _table([person]))
    if len(days) > 1:
        parts.append(f"<h2>Trends</h2><img src='data:image/png;base64,{_png(trends(days))}'>")
    parts.append("<h2>Days</h2>")
    for row in days:
        fig, _ = day_timeline(r, row["day"], events, alerts, day_offset_s)
        parts.append(f"<h3>Day {row['day']}</h3><img src='data:image/png;base64,{_png(fig)}'>")
    parts.append("<h2>Daily summary</h2>" + _table(days))
    parts.append(
        "<h2>Data dictionary</h2>"
        + _table([{"name": k, "unit": u, "definition": d} for k, (u, d) in DICTIONARY.items()])
    )
    parts.append("</body></html>")
    out = Path(path)
    out.write_text("\n".join(parts), encoding="utf-8")
    return out
