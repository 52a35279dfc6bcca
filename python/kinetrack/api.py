"""The notebook-facing API: `read` a recording (a DataFrame view and its metadata), `process`
it into tracks, `report` it, or drive a `Session` yourself. Re-exported by `kinetrack`:

    import kinetrack as kt
    rec = kt.read("REC")          # rec.meta, rec.to_pandas()
    tracks = kt.process("REC")    # kinetrack.estimate.tracks.Tracks
    rep = kt.report("REC", "OUT") # tables, report.html; rep["days"], rep["alerts"]

Bad input (a missing recording, NaN or inf, an impossible value) is a ValueError
(`kinetrack.KinetrackError`) naming the problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import KinetrackError
from .estimate.methods import DEFAULT_STREAM_ORIENTATION, DEFAULT_THESIS_VARIANT

# Columns of the DataFrame view: name → unit.
FRAME_UNITS = {
    "time_s": "s",
    **{f"acc_{a}_m_s2": "m/s²" for a in "xyz"},
    **{f"gyr_{a}_rad_s": "rad/s" for a in "xyz"},
}


def _path(path: Any, what: str = "recording") -> Path:
    if not isinstance(path, (str, Path)) or not str(path):
        raise KinetrackError(f"{what} must be a path; got {path!r}")
    return Path(path)


def _axis(upright_axis) -> tuple[float, float, float]:
    try:
        v = tuple(float(x) for x in upright_axis)
    except (TypeError, ValueError):
        raise KinetrackError(f"upright_axis must be three numbers; got {upright_axis!r}") from None
    if len(v) != 3 or not all(math.isfinite(x) for x in v) or not any(v):
        raise KinetrackError(f"upright_axis must be three finite numbers, not all zero; got {upright_axis!r}")
    return v


@dataclass
class Recording:
    """A recording directory, opened and checked; samples are read when asked for.

    `meta` is meta.json (device, wire format, profile, placement, subject, start time, QC);
    `events` the session log."""

    path: Path
    meta: dict
    events: list[dict] = field(default_factory=list)

    @property
    def device(self) -> str | None:
        return self.meta.get("device")

    @property
    def wire_format(self) -> str:
        from .io.recording import wire_of

        return wire_of(self.meta)

    @property
    def placement(self) -> str | None:
        return self.meta.get("placement")

    @property
    def start_time_utc(self) -> str | None:
        return self.meta.get("start_time_utc")

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(time_s (N,), acc_m_s2 (N, 3), gyr_rad_s (N, 3)) of the whole recording."""
        from .estimate.recording_arrays import open_recording, recording_arrays

        arr = recording_arrays(open_recording(self.path))
        return arr.time_s, arr.acc_m_s2, arr.gyr_rad_s

    def to_pandas(self):
        """The samples as a DataFrame: time_s, acc_{x,y,z}_m_s2, gyr_{x,y,z}_rad_s (the unit
        is in each name and in `df.attrs["units"]`); `df.attrs["meta"]` holds the metadata."""
        import pandas as pd

        t, a, g = self.arrays()
        cols = {"time_s": t}
        for i, ax in enumerate("xyz"):
            cols[f"acc_{ax}_m_s2"] = a[:, i]
        for i, ax in enumerate("xyz"):
            cols[f"gyr_{ax}_rad_s"] = g[:, i]
        df = pd.DataFrame(cols)
        df.attrs["units"] = dict(FRAME_UNITS)
        df.attrs["meta"] = dict(self.meta)
        return df

    def __len__(self) -> int:
        n = (self.meta.get("samples") or {}).get("rows")
        return int(n) if n is not None else len(self.arrays()[0])


def read(path, *, tz: str | None = None, columns: dict | None = None):
    """Open a recording: a kinetrack recording directory (meta.json, events.jsonl, raw.bin,
    samples.parquet), or a research device's file (Axivity .cwa, ActiGraph .gt3x, GENEActiv
    .bin, Matrix .BIN, CSV/Parquet with a `columns` map; format from the content). Both give
    `arrays()`, `to_pandas()`, `start_time_utc` and metadata. `tz`: the patient's zone where
    the device does not state one."""
    from .estimate.recording_arrays import open_recording_checks
    from .io.recording import read_events
    from .io.recording_chunks import open_meta

    if isinstance(path, (str, Path)) and Path(path).is_file():
        from .io.devices import open_device_file

        return open_device_file(path, tz=tz, columns=columns)
    p = _path(path)
    open_recording_checks(p)
    meta, _ = open_meta(p)
    return Recording(p, meta, read_events(p))


def process(
    path,
    *,
    orientation: str = DEFAULT_STREAM_ORIENTATION,
    variant: str = DEFAULT_THESIS_VARIANT,
    profile: str | None = None,
    write: bool = True,
    startup: bool = True,
):
    """Tracks (orientation, gyro bias, rest, velocity, position, "down") of a recording, and
    with `write` its tracks.parquet and qc.json — what `kinetrack process` does."""
    from .estimate.pipeline import process_recording

    rec = path.path if isinstance(path, Recording) else _path(path)
    return process_recording(
        rec, orientation=orientation, variant=variant, profile=profile, write=write, startup=startup
    )


def report(
    path,
    out,
    *,
    upright_axis=(0.0, 0.0, 1.0),
    with_falls: bool = True,
    title: str | None = None,
    tz: str | None = None,
    pdf: bool = False,
) -> dict:
    """The activity report of a recording into `out` (tables, data dictionary, analysis.json,
    report.html with report_files/, report.pdf with `pdf` when Chromium is installed), days
    cut at local midnights of `tz` (default: the recording's zone, else UTC); returns days,
    person, events, alerts, files and QC."""
    from .analyse.report import report_recording

    rec = path.path if isinstance(path, Recording) else _path(path)
    return report_recording(
        rec, _path(out, "out"), _axis(upright_axis), with_falls=bool(with_falls), title=title, tz=tz, pdf=bool(pdf)
    )
