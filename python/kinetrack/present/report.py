"""Process a recording and present it: tracks + QC in the recording, figures and the HTML summary
in an output directory. Returns every file written, in order."""

from __future__ import annotations

import json
from pathlib import Path

from ..estimate.pipeline import QC_FILE, TRACKS_FILE, open_recording, process_recording, qc_summary, recording_arrays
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


def report_recording(
    recording: str | Path,
    out_dir: str | Path,
    truth: str | Path | None = None,
    variant: str = "fixed",
    orientation: str = "thesis",
    figure_spec: str = "all",
    title: str | None = None,
    details: dict[str, str] | None = None,
    label: str | None = None,
) -> list[Path]:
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
        on_disk = json.loads((recording / QC_FILE).read_text())
        on_disk["inclination_error"] = errors
        (recording / QC_FILE).write_text(json.dumps(on_disk, indent=2) + "\n")
    src = figures.Source(
        label=label or recording_label(recording, arrays.meta),
        time_s=arrays.time_s,
        acc_m_s2=arrays.acc_m_s2,
        gyr_rad_s=arrays.gyr_rad_s,
        tracks=tracks,
        truth_quat=truth_quat,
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
        )
    )
    return written
