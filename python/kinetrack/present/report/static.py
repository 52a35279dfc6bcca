"""Static PNG versions of the report's plots for print (matplotlib, Agg canvas, no pyplot
state): the two day × hour heat maps and one timeline per day, drawn from the same view data as
the interactive Plotly figures. The page shows them only in print (and so in the PDF), where
an image prints the same in every browser."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import POSTURE_COLORS, POSTURE_NAMES


def _figure(w_in: float, h_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w_in, h_in), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def heatmap_png(path: Path, matrix: np.ndarray, day_labels: list[str], title: str, unit: str, cmap: str) -> Path:
    fig = _figure(7.5, 0.9 + 0.28 * len(day_labels))
    ax = fig.add_subplot()
    m = np.ma.masked_invalid(np.asarray(matrix, float))
    im = ax.imshow(m, aspect="auto", cmap=cmap, interpolation="nearest")
    ax.set_xticks(range(24), [f"{h:02d}" for h in range(24)], fontsize=7)
    ax.set_yticks(range(len(day_labels)), day_labels, fontsize=7)
    ax.set_xlabel("local hour", fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, label=unit, shrink=0.9)
    fig.savefig(path)
    return path


def timeline_png(path: Path, tl: dict, title: str) -> Path:
    fig = _figure(7.5, 2.2)
    ax_p, ax_e = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [1, 2]})
    x = np.asarray(tl["x_h"], float)
    post = np.array([np.nan if v is None else v for v in tl["posture"]], float)
    for c, (name, color) in enumerate(zip(POSTURE_NAMES, POSTURE_COLORS)):
        sel = post == c
        ax_p.scatter(x[sel], post[sel], s=2, marker="s", color=color, label=name)
    ax_p.set_yticks(range(4), POSTURE_NAMES, fontsize=6)
    ax_p.set_ylim(-0.6, 3.6)
    e = np.array([np.nan if v is None else v for v in tl["enmo_mg"]], float)
    ax_e.plot(x, e, lw=0.6, color="#1f77b4")
    ax_e.set_ylabel("ENMO (mg)", fontsize=7)
    for ax in (ax_p, ax_e):
        for a, z in tl["nonwear"]:
            ax.axvspan(a, z, color="#999", alpha=0.35, lw=0)
        for m in tl["marks"]:
            ax.axvline(m["x"], color="#d62728", lw=0.8)
    for a, z in tl["walks"]:
        ax_e.axvspan(a, max(z, a + 0.01), color="#2e8b57", alpha=0.35, lw=0)
    ax_e.set_xlim(0, tl["length_h"])
    ax_e.set_xticks(tl["tickvals"], tl["ticktext"], fontsize=6)
    ax_e.tick_params(axis="y", labelsize=6)
    ax_e.set_xlabel("local time", fontsize=7)
    ax_p.set_title(title, fontsize=8, loc="left")
    fig.savefig(path)
    return path
