"""The patient report: one HTML document a physician reads in a minute (headline against the
patient's own baseline, then clock-time detail: activity by hour, day timelines with non-wear,
sleep, alerts, tables, the data dictionary), rendered from Jinja2 templates with autoescaping,
Plotly (bundled offline) for interactive plots, and a PDF printed by headless Chromium.

`present_recording` (process a recording, then its figures and QC summary) lives in
`present.recording` and is re-exported here for its callers."""

from __future__ import annotations

from ..recording import FIGURES_DIR, SUMMARY_FILE, present_recording, recording_label

__all__ = ["FIGURES_DIR", "SUMMARY_FILE", "present_recording", "recording_label"]
