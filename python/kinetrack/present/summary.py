"""A short, self-contained HTML summary of one processed recording: QC counters, the orientation
error against ground truth when there is one, and the figures embedded as base64 PNGs (so the file
can be mailed or archived on its own)."""

from __future__ import annotations

import base64
import html
from collections.abc import Iterable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from ..constants import GAP_FACTOR

# Decoder counters shown first, in this order; any other numeric counter follows.
DECODER_KEYS = ("frames", "framing_errors", "gaps", "bytes_skipped", "tick_wraps", "duplicate_ticks", "bytes_in")


def _rows(pairs: Iterable[tuple[str, str]]) -> str:
    return "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in pairs)


def _fmt(v: Any, digits: int = 3) -> str:
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, int):
        return f"{v:,}"
    if isinstance(v, float):
        return f"{v:.{digits}g}" if abs(v) < 1e-3 or abs(v) >= 1e5 else f"{v:.{digits}f}"
    return str(v)


def qc_rows(qc: dict[str, Any]) -> list[tuple[str, str]]:
    decoder = dict(qc.get("decoder") or {})
    rows = [(k.replace("_", " "), _fmt(decoder.pop(k))) for k in DECODER_KEYS if k in decoder]
    rows += [(k.replace("_", " "), _fmt(v)) for k, v in sorted(decoder.items())]
    timing = qc.get("timing") or {}
    if "samples" in timing:
        rows.append(("samples", _fmt(timing["samples"])))
    if "duration_s" in timing:
        rows.append(("duration", f"{timing['duration_s']:.2f} s"))
    if "rate_mean_hz" in timing:
        rows.append(("sample rate, mean", f"{timing['rate_mean_hz']:.2f} Hz"))
        rows.append(
            (
                "sample interval, mean ± jitter (std)",
                f"{1e3 * timing['dt_mean_s']:.2f} ± {1e3 * timing['dt_jitter_s']:.2f} ms",
            )
        )
        rows.append(
            ("sample interval, min – max", f"{1e3 * timing['dt_min_s']:.2f} – {1e3 * timing['dt_max_s']:.2f} ms")
        )
    if "timing_gaps" in timing:
        rows.append(
            (
                f"gaps in time (> {GAP_FACTOR:g} median intervals)",
                f"{timing['timing_gaps']} ({timing['gap_time_s']:.2f} s)",
            )
        )
    if "rest_fraction" in qc:
        rows.append(("time at rest (filter)", f"{100 * qc['rest_fraction']:.1f} %"))
    return rows


def render(
    title: str,
    qc: dict[str, Any],
    figures: list[Path],
    errors: dict[str, Any] | None = None,
    details: dict[str, str] | None = None,
    embed: bool = True,
    links: dict[str, str] | None = None,
) -> str:
    """The HTML text. `errors` holds inclination `rmse_deg`, `max_deg`, `samples` (or None);
    `links`: label → relative address of related pages (the reports), listed first."""
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>",
        "body{font-family:system-ui,sans-serif;max-width:60em;margin:2em auto;padding:0 1em;color:#222}",
        "table{border-collapse:collapse;margin:0.5em 0 1.5em}th,td{border:1px solid #ccc;padding:0.25em 0.7em;text-align:left}",
        "th{background:#f4f4f4;font-weight:normal}td{font-variant-numeric:tabular-nums}",
        "figure{margin:1em 0}img{max-width:100%;border:1px solid #ddd}figcaption{color:#555}",
        "</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f"<p>Generated {datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')} by kinetrack.</p>",
    ]
    if links:
        items = "".join(
            f"<li><a href='{html.escape(href, quote=True)}'>{html.escape(label)}</a></li>"
            for label, href in links.items()
        )
        parts += ["<h2>Reports</h2><ul id='reports'>", items, "</ul>"]
    if details:
        parts += ["<h2>Run</h2><table>", _rows(details.items()), "</table>"]
    parts += ["<h2>Quality control</h2><table>", _rows(qc_rows(qc)) or "<tr><td>no counters</td></tr>", "</table>"]
    parts.append("<h2>Orientation error against ground truth</h2>")
    if errors and errors.get("samples"):
        parts += [
            "<table>",
            _rows(
                [
                    ("inclination RMSE", f"{errors['rmse_deg']:.2f}°"),
                    ("inclination max", f"{errors['max_deg']:.2f}°"),
                    ("samples compared", _fmt(int(errors["samples"]))),
                ]
            ),
            "</table>",
        ]
    else:
        parts.append("<p>No ground truth for this recording.</p>")
    parts.append("<h2>Figures</h2>")
    for fig in figures:
        fig = Path(fig)
        if embed:
            src = "data:image/png;base64," + base64.b64encode(fig.read_bytes()).decode("ascii")
        else:
            src = html.escape(fig.name)
        parts.append(
            f"<figure><img src='{src}' alt='{html.escape(fig.stem)}'><figcaption>{html.escape(fig.name)}</figcaption></figure>"
        )
    parts.append("</body></html>\n")
    return "\n".join(parts)


def write_summary(path: str | Path, title: str, qc: dict[str, Any], figures: list[Path], **kwargs: Any) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render(title, qc, figures, **kwargs), encoding="utf-8")
    return path
