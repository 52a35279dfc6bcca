"""Plotly figure specifications (plain JSON: data + layout) for the report; plotly.js, bundled
offline beside the report, draws them. Text that came from a recording (event kinds, rule
names) is HTML-escaped before it enters a spec, since plotly.js interprets a few tags in
labels; the specs reach the page through `to_script_json`, which cannot close a script tag."""

from __future__ import annotations

import html
import json

import numpy as np

POSTURE_NAMES = ("lying", "sitting", "standing", "moving")
POSTURE_COLORS = ("#7b4fa0", "#e08a2c", "#3b9b3b", "#c0392b")
FONT = {"family": "system-ui, sans-serif", "size": 11}


def to_script_json(obj) -> str:
    """JSON safe inside <script>: '<', '>' and '&' as unicode escapes."""
    text = json.dumps(obj, allow_nan=False, default=_plain)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _plain(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def _clean(m: np.ndarray) -> list:
    return [[None if not np.isfinite(v) else round(float(v), 2) for v in row] for row in m]


def heatmap(matrix: np.ndarray, day_labels: list[str], title: str, unit: str, colorscale: str = "YlGnBu") -> dict:
    hours = [f"{h:02d}" for h in range(24)]
    return {
        "data": [
            {
                "type": "heatmap",
                "z": _clean(matrix),
                "x": hours,
                "y": [html.escape(s) for s in day_labels],
                "colorscale": colorscale,
                "reversescale": colorscale == "YlGnBu",
                "hoverongaps": False,
                "colorbar": {"title": {"text": unit}, "thickness": 12},
                "hovertemplate": "%{y} %{x}:00 — %{z} " + unit + "<extra></extra>",
            }
        ],
        "layout": {
            "title": {"text": title, "font": {"size": 13}},
            "height": 90 + 26 * len(day_labels),
            "margin": {"l": 110, "r": 20, "t": 36, "b": 36},
            "xaxis": {"title": {"text": "local hour"}, "dtick": 1},
            "yaxis": {"autorange": "reversed"},
            "font": FONT,
        },
    }


def day_timeline(tl: dict, title: str) -> dict:
    """Posture (top row) and 1-min ENMO (bottom) on local hours; non-wear shaded grey across
    both rows, walking bouts green, events and alerts as red lines."""
    shapes, annotations = [], []
    for a, z in tl["nonwear"]:
        shapes.append(
            {
                "type": "rect",
                "xref": "x",
                "yref": "paper",
                "x0": a,
                "x1": z,
                "y0": 0,
                "y1": 1,
                "fillcolor": "#999",
                "opacity": 0.35,
                "line": {"width": 0},
                "layer": "below",
            }
        )
    for a, z in tl["walks"]:
        shapes.append(
            {
                "type": "rect",
                "xref": "x",
                "yref": "y2 domain",
                "x0": a,
                "x1": max(z, a + 0.01),
                "y0": 0,
                "y1": 1,
                "fillcolor": "#2e8b57",
                "opacity": 0.35,
                "line": {"width": 0},
            }
        )
    for k, m in enumerate(sorted(tl["marks"], key=lambda m: m["x"])):
        shapes.append(
            {
                "type": "line",
                "xref": "x",
                "yref": "paper",
                "x0": m["x"],
                "x1": m["x"],
                "y0": 0,
                "y1": 1,
                "line": {"color": "#d62728", "width": 1.5},
            }
        )
        annotations.append(
            {
                "x": m["x"],
                "y": 1.0,
                "xref": "x",
                "yref": "paper",
                "yanchor": "bottom",
                "showarrow": False,
                "text": html.escape(f"{m['text']} {m['when']}"),
                "font": {"color": "#d62728", "size": 10},
                "yshift": -12 * (k % 3),  # neighbours on three rows, not on top of each other
                "xanchor": "left",
            }
        )
    data = [
        {
            "type": "scatter",
            "mode": "markers",
            "x": tl["x_h"],
            "y": tl["posture"],
            "yaxis": "y",
            "marker": {
                "size": 4,
                "symbol": "square",
                "color": [POSTURE_COLORS[p] if p is not None else "#fff" for p in tl["posture"]],
            },
            "name": "posture",
            "hoverinfo": "skip",
            "showlegend": False,
        },
        {
            "type": "scatter",
            "mode": "lines",
            "x": tl["x_h"],
            "y": tl["enmo_mg"],
            "yaxis": "y2",
            "line": {"width": 1, "color": "#1f77b4"},
            "name": "ENMO (1-min mean)",
            "connectgaps": False,
            "hovertemplate": "%{y:.0f} mg<extra></extra>",
        },
    ]
    return {
        "data": data,
        "layout": {
            "title": {"text": html.escape(title), "font": {"size": 12}, "x": 0.01},
            "height": 250,
            "margin": {"l": 70, "r": 20, "t": 40, "b": 36},
            "showlegend": False,
            "font": FONT,
            "xaxis": {
                "range": [0, tl["length_h"]],
                "tickvals": tl["tickvals"],
                "ticktext": tl["ticktext"],
                "title": {"text": "local time"},
                "anchor": "y2",
            },
            "yaxis": {
                "domain": [0.68, 1.0],
                "tickvals": [0, 1, 2, 3],
                "ticktext": list(POSTURE_NAMES),
                "range": [-0.6, 3.6],
                "fixedrange": True,
            },
            "yaxis2": {"domain": [0.0, 0.6], "title": {"text": "ENMO (mg)"}, "rangemode": "tozero", "fixedrange": True},
            "shapes": shapes,
            "annotations": annotations,
        },
    }


def trends(days: list[dict], columns: list[tuple[str, str, str]]) -> dict:
    """Small multiples of daily values; invalid days as open grey markers."""
    n = len(columns)
    data, layout = (
        [],
        {"height": 120 * n + 60, "margin": {"l": 70, "r": 20, "t": 20, "b": 40}, "showlegend": False, "font": FONT},
    )
    labels = [html.escape(str(d.get("date", d["day"]))) for d in days]
    gap = 0.04
    h = (1.0 - gap * (n - 1)) / n
    for i, (col, label, unit) in enumerate(columns):
        ax = "" if i == 0 else str(i + 1)
        y = [None if not np.isfinite(float(d.get(col, np.nan))) else float(d.get(col)) for d in days]
        valid = [bool(d.get("valid_day")) for d in days]
        data.append(
            {
                "type": "scatter",
                "mode": "lines+markers",
                "x": labels,
                "y": y,
                "xaxis": "x",
                "yaxis": f"y{ax}",
                "marker": {
                    "size": 7,
                    "color": ["#1f77b4" if v else "#fff" for v in valid],
                    "line": {"color": ["#1f77b4" if v else "#999" for v in valid], "width": 1.5},
                },
                "line": {"color": "#1f77b4", "width": 1},
                "hovertemplate": f"%{{x}}: %{{y:.2f}} {unit}<extra>{label}</extra>",
            }
        )
        top = 1.0 - i * (h + gap)
        layout[f"yaxis{ax}"] = {
            "domain": [top - h, top],
            "title": {"text": f"{label}<br>({unit})", "font": {"size": 10}},
            "rangemode": "tozero",
        }
    layout["xaxis"] = {"anchor": f"y{n if n > 1 else ''}", "type": "category"}
    return {"data": data, "layout": layout}


def nights_plot(nights: list[dict], clock) -> dict:
    """Each night's sleep period as a bar on the clock from 18:00 to 12:00 (hours after noon)."""
    ys, base, length, text = [], [], [], []
    for n in nights:
        noon = n["bedtime_s"] - ((clock.local(n["bedtime_s"]).hour - 12) % 24) * 3600.0
        noon -= clock.local(n["bedtime_s"]).minute * 60.0 + clock.local(n["bedtime_s"]).second
        ys.append(html.escape(clock.date(noon)))
        base.append((n["bedtime_s"] - noon) / 3600.0)
        length.append((n["wake_s"] - n["bedtime_s"]) / 3600.0)
        text.append(f"{n['bedtime']} → {n['wake']}")
    ticks = list(range(6, 25, 2))
    return {
        "data": [
            {
                "type": "bar",
                "orientation": "h",
                "y": ys,
                "x": length,
                "base": base,
                "text": text,
                "textposition": "inside",
                "marker": {"color": "#7b4fa0"},
                "hoverinfo": "text",
            }
        ],
        "layout": {
            "height": 80 + 40 * max(len(nights), 1),
            "margin": {"l": 110, "r": 20, "t": 10, "b": 40},
            "xaxis": {
                "range": [6, 24],
                "tickvals": ticks,
                "ticktext": [f"{(12 + t) % 24:02d}:00" for t in ticks],
                "title": {"text": "local time"},
            },
            "yaxis": {"autorange": "reversed", "type": "category"},
            "font": FONT,
        },
    }
