"""The QC summary of a processed recording (`qc.json`): the decoder's counters and the timing
(sample rate, jitter, gaps), accumulated chunk by chunk by `TimingQC`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import GAP_FACTOR
from ..errors import FormatError
from .tracks import Tracks

QC_FILE = "qc.json"
QC_FORMAT = "kinetrack-qc"
QC_VERSION = 1


class TimingQC:
    """Sample rate and its irregularity, accumulated chunk by chunk from the per-sample times
    (which come from the tick). Rate and jitter are over the intervals between consecutive
    frames; gaps (longer than GAP_FACTOR typical intervals, the typical one being the median of
    the first chunk) are counted apart so one disconnect does not swamp the jitter."""

    def __init__(self) -> None:
        self.samples = 0
        self.first_s: float | None = None
        self.last_s: float | None = None
        self.median_dt_s: float | None = None
        self.n_ok = 0
        self.sum_ok = 0.0
        self.sumsq_ok = 0.0
        self.min_ok = float("inf")
        self.max_ok = 0.0
        self.gaps = 0
        self.gap_time_s = 0.0

    def add(self, time_s: np.ndarray) -> TimingQC:
        time_s = np.asarray(time_s, dtype=np.float64)
        if time_s.size == 0:
            return self
        joined = time_s if self.last_s is None else np.concatenate([[self.last_s], time_s])
        self.first_s = float(time_s[0]) if self.first_s is None else self.first_s
        self.last_s = float(time_s[-1])
        self.samples += int(time_s.size)
        dt = np.diff(joined)
        if dt.size == 0:
            return self
        if self.median_dt_s is None:
            self.median_dt_s = float(np.median(dt))
        gap = dt > GAP_FACTOR * self.median_dt_s
        ok = dt[~gap]
        self.gaps += int(gap.sum())
        self.gap_time_s += float(dt[gap].sum())
        if ok.size:
            self.n_ok += int(ok.size)
            self.sum_ok += float(ok.sum())
            self.sumsq_ok += float(np.dot(ok, ok))
            self.min_ok = min(self.min_ok, float(ok.min()))
            self.max_ok = max(self.max_ok, float(ok.max()))
        return self

    def result(self) -> dict[str, float]:
        if self.samples < 2 or self.n_ok == 0:
            return {"samples": int(self.samples), "duration_s": 0.0}
        mean = self.sum_ok / self.n_ok
        var = max(self.sumsq_ok / self.n_ok - mean * mean, 0.0)
        return {
            "samples": int(self.samples),
            "duration_s": float(self.last_s - self.first_s),
            "rate_mean_hz": float(1.0 / mean),
            "dt_mean_s": float(mean),
            "dt_jitter_s": float(np.sqrt(var)),
            "dt_min_s": float(self.min_ok),
            "dt_max_s": float(self.max_ok),
            "timing_gaps": int(self.gaps),
            "gap_time_s": float(self.gap_time_s),
        }


def timing_qc(time_s: np.ndarray) -> dict[str, float]:
    """`TimingQC` of one array of sample times."""
    return TimingQC().add(time_s).result()


def qc_summary(
    meta: dict, time_s: np.ndarray | None, tracks: Tracks | None = None, timing: TimingQC | None = None
) -> dict[str, Any]:
    """QC of one processed recording: the decoder's counters (from meta.json) and the timing
    (from `time_s`, or from a `TimingQC` accumulated while streaming)."""
    decoder = meta.get("qc") or {}
    qc: dict[str, Any] = {
        "format": QC_FORMAT,
        "version": QC_VERSION,
        "decoder": {k: v for k, v in decoder.items() if isinstance(v, (int, float))},
        "timing": timing.result() if timing is not None else timing_qc(time_s),
    }
    if tracks is not None and len(tracks):
        qc["method"] = dict(tracks.method)
        qc["rest_fraction"] = float(np.mean(tracks.rest))
        qc["final_pos_m"] = [float(v) for v in tracks.pos_m[-1]]
    return qc


def read_qc(path: str | Path) -> dict[str, Any]:
    file = Path(path) / QC_FILE
    if not file.is_file():
        raise FormatError(f"{file}: no QC summary; run `kinetrack process` first")
    from ..io.atomic import check_output

    check_output(file)
    return json.loads(file.read_text())
