"""Process a recording and present it: tracks + QC in the recording, figures and the HTML summary
in an output directory. Returns every file written, in order."""

from __future__ import annotations

from pathlib import Path

from ..estimate.methods import DEFAULT_STREAM_ORIENTATION, DEFAULT_THESIS_VARIANT
from ..estimate.pipeline import process_recording
from ..estimate.qc import QC_FILE, qc_summary, read_qc
from ..estimate.recording_arrays import open_recording, recording_arrays
from ..estimate.tracks import TRACKS_FILE
from . import figures
from .summary import write_summary
from .truth import aligned_truth_quat, error_stats_deg, inclination_error_rad, load_truth

SUMMARY_FILE = "summary.html"
FIGURES_DIR = "figures"


def recording_label(path: Path, meta: dict) -> str:
    """`DIR (device, start date)` — what a figure title needs to identify its data."""
    start = str(meta.get("start_time_utc") or "")[:16].replace("T", " ")
    parts = [p for p in (meta.get("device"), start and f"recorded {start} UTC") if p]
    return f"{path.name} ({', '.join(parts)})" if parts else path.name


def present_recording(
    recording: str | Path,
    out_dir: str | Path,
    truth: str | Path | None = None,
    variant: str = DEFAULT_THESIS_VARIANT,
    orientation: str = DEFAULT_STREAM_ORIENTATION,
    figure_spec: str = "all",
    title: str | None = None,
    details: dict[str, str] | None = None,
    label: str | None = None,
    window_s: tuple[float, float] | None = None,
    links: dict[str, str] | None = None,
) -> list[Path]:
    """Process a recording and present it (the device-side demo's report: tracks and QC,
    figures, summary.html; the patient report is `analyse.report.report_recording`). Tracks and
    QC of the whole recording; the figures of `window_s` (recording seconds,
    e.g. the moments around a fall in a day-long recording) or of all of it. `links`: label →
    address (relative to `out_dir`) of reports the summary points to."""
    recording, out_dir = Path(recording), Path(out_dir)
    arrays = recording_arrays(open_recording(recording))
    tracks = process_recording(recording, variant=variant, orientation=orientation, arrays=arrays)
    written = [recording / TRACKS_FILE, recording / QC_FILE]
    qc = qc_summary(arrays.meta, arrays.time_s, tracks)
    truth_quat, errors = None, None
    if truth is not None:
        truth_quat = aligned_truth_quat(load_truth(truth), arrays.tick, arrays.time_s, arrays.raw)
        errors = error_stats_deg(inclination_error_rad(tracks.quat, truth_quat))
        qc["inclination_error"] = errors
        on_disk = read_qc(recording)
        on_disk["inclination_error"] = errors
        from ..io.atomic import Commit

        with Commit(recording) as commit:  # through the recording's output manifest, atomically
            commit.write_json(QC_FILE, on_disk)
    import numpy as np

    sel = np.ones(arrays.time_s.shape[0], dtype=bool)
    if window_s is not None:
        sel = (arrays.time_s >= window_s[0]) & (arrays.time_s <= window_s[1])
        if sel.sum() < 10:
            from ..errors import KinetrackError

            raise KinetrackError(f"figure window {window_s[0]:.1f}–{window_s[1]:.1f} s holds {int(sel.sum())} samples")
        qc["figure_window_s"] = [float(window_s[0]), float(window_s[1])]
    src = figures.Source(
        label=label or recording_label(recording, arrays.meta),
        time_s=arrays.time_s[sel],
        acc_m_s2=arrays.acc_m_s2[sel],
        gyr_rad_s=arrays.gyr_rad_s[sel],
        tracks=tracks.window(sel),
        truth_quat=None if truth_quat is None else truth_quat[sel],
    )
    pngs = [p.path for p in figures.make_figures(src, figure_spec, out_dir / FIGURES_DIR)]
    written += pngs
    run = {"recording": str(recording), "orientation method": tracks.method.get("orientation", "")}
    run.update(details or {})
    written.append(
        write_summary(
            out_dir / SUMMARY_FILE,
            title or f"kinetrack summary: {recording.name}",
            qc,
            pngs,
            errors=errors,
            details=run,
            links=links,
        )
    )
    return written
