"""A recording's samples as the estimators need them: time and calibrated SI arrays
(`RecordingArrays`) from its sample table, whole or chunk by chunk, re-calibrated from the raw
counts when a profile is given."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError


@dataclass
class RecordingArrays:
    """The columns of a recording the estimators need, in SI, and its metadata."""

    time_s: np.ndarray
    acc_m_s2: np.ndarray
    gyr_rad_s: np.ndarray
    tick: np.ndarray | None = None
    tick_unwrapped: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    raw: np.ndarray | None = None  # (N, 9) counts as received


def open_recording(path: str | Path):
    """`read_recording` with the errors a user can act on."""
    path = Path(path)
    open_recording_checks(path)
    from ..io.recording import read_recording

    return read_recording(path)


def open_recording_checks(path: Path) -> None:
    if not path.exists():
        raise FormatError(f"{path}: no such recording directory")
    if not path.is_dir():
        raise FormatError(f"{path}: not a recording (expected a directory with meta.json)")


def _column(samples: Any, name: str) -> np.ndarray | None:
    """One column of the recording's sample table (a pyarrow table), None if it has none."""
    return samples.column(name).to_numpy() if name in samples.column_names else None


def _columns3(samples: Any, fmt: str) -> np.ndarray | None:
    cols = [_column(samples, fmt.format(a)) for a in "xyz"]
    if any(c is None for c in cols):
        return None
    return np.column_stack(cols).astype(np.float64)


def recording_arrays(recording: Any, profile: str | None = None) -> RecordingArrays:
    """Time and calibrated SI arrays of a recording; with `profile`, re-calibrate the raw counts."""
    from ..calibrate import load_profile

    cal = load_profile(profile) if profile is not None else None
    return arrays_from_table(recording.samples, dict(getattr(recording, "meta", {}) or {}), cal)


def _calibration_counts(samples: Any, meta: dict, cal_profile: Any) -> np.ndarray | None:
    """(N, 9) counts for `Profile.apply` from the table's raw words, read by the recording's
    wire format (thesis22 fields as they are; imu28 int16 words as offset binary)."""
    from ..io.recording_wire import table_counts

    prof = meta.get("profile") if isinstance(meta.get("profile"), dict) else {}
    wire = meta.get("wire_format") or prof.get("wire_format")
    if cal_profile is not None:
        mid = cal_profile["adc"]["mid_scale_counts"]
    else:
        mid = (prof.get("adc") or {}).get("mid_scale_counts", 4096.0)
    return table_counts(samples, wire, mid)


def arrays_from_table(samples: Any, meta: dict, cal_profile: Any = None) -> RecordingArrays:
    """`RecordingArrays` of one sample table (a whole recording or one chunk of it);
    `cal_profile` (a loaded Profile) re-calibrates the raw counts."""
    time_s = _column(samples, "time_s")
    if time_s is None:
        raise FormatError("recording samples have no time_s column")
    time_s = np.asarray(time_s, dtype=np.float64)
    raw = _calibration_counts(samples, meta, cal_profile)
    if cal_profile is not None:
        if raw is None:
            raise FormatError("recording samples have no raw_0.. columns (sample words) to re-calibrate")
        cal = cal_profile.apply(raw)
        acc, gyr = np.asarray(cal.acc_m_s2, np.float64), np.asarray(cal.gyr_rad_s, np.float64)
    else:
        acc = _columns3(samples, "acc_{}_m_s2")
        gyr = _columns3(samples, "gyr_{}_rad_s")
        if acc is None or gyr is None:
            raise FormatError("recording samples have no acc_{x,y,z}_m_s2 / gyr_{x,y,z}_rad_s columns")
    return RecordingArrays(
        time_s,
        acc,
        gyr,
        tick=_column(samples, "tick"),
        tick_unwrapped=_column(samples, "tick_unwrapped"),
        meta=meta,
        raw=raw,
    )


def _chunks(n: int, chunk_rows: int) -> Iterator[slice]:
    for start in range(0, n, chunk_rows):
        yield slice(start, min(n, start + chunk_rows))


def slice_arrays(arrays: RecordingArrays, chunk_rows: int) -> Iterator[RecordingArrays]:
    for sl in _chunks(arrays.time_s.shape[0], chunk_rows):
        yield RecordingArrays(arrays.time_s[sl], arrays.acc_m_s2[sl], arrays.gyr_rad_s[sl], meta=arrays.meta)


def file_chunks(path: Path, chunk_rows: int, profile: str | None) -> tuple[dict, Iterator[RecordingArrays]]:
    """The recording's meta and its samples as `RecordingArrays` chunks, read lazily."""
    from ..io.recording_chunks import iter_samples, open_meta

    open_recording_checks(path)
    meta, _ = open_meta(path)
    cal = None
    if profile is not None:
        from ..calibrate import load_profile

        cal = load_profile(profile)
    return meta, (arrays_from_table(t, meta, cal) for t in iter_samples(path, chunk_rows))
