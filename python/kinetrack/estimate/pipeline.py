"""Turn a recording (or calibrated arrays) into `Tracks`: orientation, gyro bias, rest, velocity,
position and the "down" vector in the sensor frame, and write them as `tracks.parquet` plus a QC
summary (`qc.json`) into the recording directory.

The filters themselves live in the Rust core; this module only chooses one (by placement, later
by more), feeds it in chunks so memory stays flat for long recordings, and records which `method`
produced each column so a later reader knows what it is looking at. The pieces it uses have
their own files: `tracks.py` (`Tracks`, `read_tracks`), `qc.py` (`TimingQC`, `qc_summary`,
`read_qc`), `recording_arrays.py` (`RecordingArrays`, `arrays_from_table`, `open_recording`);
import them from there.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError, KinetrackError
from .methods import (
    DEFAULT_STREAM_ORIENTATION,
    DEFAULT_THESIS_VARIANT,
    NO_POSITION,
    stream_orientation,
    stream_orientation_of_label,
    thesis_variant,
    thesis_variant_of_label,
)
from .qc import QC_FILE, TimingQC, qc_summary
from .recording_arrays import RecordingArrays, file_chunks, slice_arrays
from .tracks import TRACKS_FILE, Tracks, down_in_sensor

__all__ = [
    "DEFAULT_CHUNK_ROWS",
    "STARTUP_SPAN_S",
    "TrackEstimator",
    "choose_method",
    "estimate_tracks",
    "process_recording",
    "startup_params",
]
# 64 k rows of float64 columns is a few MB: small enough for any machine, large enough that the
# per-call overhead of the binding is negligible.
DEFAULT_CHUNK_ROWS = 65536
# Seconds of samples read before filtering starts: more than the start-up calibration's window.
STARTUP_SPAN_S = 30.0


def choose_method(
    placement: str | None = None,
    variant: str = DEFAULT_THESIS_VARIANT,
    orientation: str = DEFAULT_STREAM_ORIENTATION,
    position: bool = True,
) -> dict[str, str]:
    """Which estimator runs for a sensor placement.

    Position (velocity, displacement) comes from the thesis filter for every placement today;
    orientation, gyro bias and rest come from the thesis filter or from kinetrack's causal filter
    (`orientation="kinetrack"`). With `position=False` (for an orientation source with a filter of
    its own) the thesis filter does not run and velocity and position are NaN: what an analysis
    that never reads them saves. This is the single place where the choice by placement — a
    better orientation filter, ZUPT for a foot, step-and-heading for the trunk — will be made.
    """
    thesis = thesis_variant(variant)
    source = stream_orientation(orientation)
    if not position and source.make_filter is None:
        raise KinetrackError(
            f"position=False needs an orientation filter of its own; orientation {orientation!r} is the thesis filter"
        )
    from .position import method_for

    return {
        "orientation": source.label(thesis),
        # The per-sample displacement column stays the thesis's (the baseline); the placement's
        # drift-compensated navigation runs on the whole recording after the stream (`navigation`).
        "position": thesis.label if position else NO_POSITION,
        "navigation": method_for(placement),
        "placement": placement or "unknown",
    }


class TrackEstimator:
    """Streaming estimator: feed calibrated chunks in order; its state carries across chunks, so
    chunked processing equals one straight run. `params` go to the thesis filter."""

    def __init__(self, method: dict[str, str], **params: Any) -> None:
        from .. import _core

        variant = thesis_variant_of_label(method.get("position", ""))
        source = stream_orientation_of_label(method.get("orientation", ""), variant)
        self.method = dict(method)
        self._thesis = None if variant is None else _core.ThesisFilter(variant=variant.name, **params)
        self._orient = source.make_filter() if source.make_filter is not None else None

    def get_state(self) -> dict:
        state = {}
        if self._thesis is not None:
            state["thesis"] = self._thesis.get_state()
        if self._orient is not None:
            state["orientation"] = self._orient.get_state()
        return state

    def set_state(self, state: dict) -> None:
        if self._thesis is not None:
            self._thesis.set_state(state["thesis"])
        if self._orient is not None:
            self._orient.set_state(state["orientation"])

    def run(self, time_s: np.ndarray, acc_m_s2: np.ndarray, gyr_rad_s: np.ndarray) -> Tracks:
        args = (
            np.ascontiguousarray(time_s, dtype=np.float64),
            np.ascontiguousarray(acc_m_s2, dtype=np.float64),
            np.ascontiguousarray(gyr_rad_s, dtype=np.float64),
        )
        n = args[0].shape[0]
        out = self._thesis.run(*args) if self._thesis is not None else None
        orient = out if self._orient is None else self._orient.run(*args)
        if out is None:
            out = {"vel_m_s": np.full((n, 3), np.nan), "pos_m": np.full((n, 3), np.nan)}
        quat = np.asarray(orient["quat"], dtype=np.float64)
        return Tracks(
            time_s=args[0].copy(),
            quat=quat,
            gyr_bias_rad_s=np.asarray(orient["gyr_bias_rad_s"], dtype=np.float64),
            rest=np.asarray(orient["rest"], dtype=bool),
            vel_m_s=np.asarray(out["vel_m_s"], dtype=np.float64),
            pos_m=np.asarray(out["pos_m"], dtype=np.float64),
            down_sensor=down_in_sensor(quat),
            method=dict(self.method),
        )


def startup_params(
    time_s: np.ndarray, acc_m_s2: np.ndarray, gyr_rad_s: np.ndarray, variant: str, params: dict[str, Any]
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Initial gyro bias and orientation from the start-up window (DESIGN: "average the first
    samples at rest"), for a variant that takes it (`ThesisVariant.startup_calibration`: the
    fixed one; the published one keeps the MATLAB's own 1000-packet start-up). Returns the filter parameters to add and a report for the QC (None if not used).
    A start that is not at rest is reported, and the filter starts from its own defaults."""
    if (
        not thesis_variant(variant).startup_calibration
        or "initial_quat" in params
        or "initial_gyr_bias_rad_s" in params
    ):
        return {}, None
    import warnings

    from ..calibrate import startup_calibration

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a moving start is reported in the QC instead
        try:
            st = startup_calibration(time_s, acc_m_s2, gyr_rad_s, strict=False)
        except ValueError as exc:  # too short a recording for the window
            return {}, {"used": False, "at_rest": False, "reasons": [str(exc)]}
    report = {
        "used": bool(st.at_rest),
        "at_rest": bool(st.at_rest),
        "reasons": list(st.reasons),
        "window_s": float(st.window_s),
        "samples": int(st.n),
        "gyr_bias_rad_s": [float(v) for v in st.gyr_bias_rad_s],
        "acc_norm_m_s2": float(st.acc_norm_m_s2),
    }
    if not st.at_rest:
        return {}, report
    extra = {
        "initial_gyr_bias_rad_s": [float(v) for v in st.gyr_bias_rad_s],
        "initial_quat": [float(v) for v in st.quat],
    }
    return extra, report


def estimate_tracks(
    time_s: np.ndarray,
    acc_m_s2: np.ndarray,
    gyr_rad_s: np.ndarray,
    variant: str = DEFAULT_THESIS_VARIANT,
    placement: str | None = None,
    startup: bool = True,
    orientation: str = DEFAULT_STREAM_ORIENTATION,
    **params: Any,
) -> Tracks:
    """Tracks from calibrated arrays in memory (a simulation, a test, a notebook)."""
    method = choose_method(placement, variant, orientation)
    if startup:
        params = {**params, **startup_params(time_s, acc_m_s2, gyr_rad_s, variant, params)[0]}
    return TrackEstimator(method, **params).run(time_s, acc_m_s2, gyr_rad_s)


def process_recording(
    path: str | Path,
    variant: str = DEFAULT_THESIS_VARIANT,
    profile: str | None = None,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    write: bool = True,
    startup: bool = True,
    orientation: str = DEFAULT_STREAM_ORIENTATION,
    arrays: RecordingArrays | None = None,
    collect: bool = True,
    qc_extra: dict[str, Any] | Callable[[Tracks], dict[str, Any]] | None = None,
    navigation: bool | None = None,
    progress: Callable[[int], Any] | None = None,
    **params: Any,
) -> Tracks | None:
    """Estimate tracks for the recording in `path` through a `Session` (estimate stage only)
    fed chunk by chunk; with `write`, also write `tracks.parquet` (one row group per chunk) and
    `qc.json` (with `qc_extra` merged in: a dict, or a function of the collected tracks) next to the samples. With `startup`, the fixed filter
    starts from the start-up calibration of the first seconds (when they are at rest).
    `params` go to the thesis filter. `arrays` from `recording_arrays` saves reading the
    recording again (`profile` is then already applied); without it the samples are read
    lazily, so with `collect=False` (return nothing, keep only one chunk in memory) memory
    stays flat however long the recording is. Samples whose time does not increase (damaged
    ticks) are dropped and counted in the QC (`samples_dropped_time`). `navigation` (default:
    as `collect`) adds the placement's drift-compensated navigation to the QC, run segment by
    segment (`nav_segments.SegmentedNavigation`), so it too needs one segment of memory.
    `progress(n)` is called with the number of samples of each chunk as it is done."""
    from ..session import Session, SessionSettings
    from ..session.settings import known_placements

    path = Path(path)
    if not isinstance(chunk_rows, (int, np.integer)) or chunk_rows < 1:
        raise KinetrackError("chunk_rows must be an integer of at least 1")
    if arrays is not None:
        meta, chunks = arrays.meta, slice_arrays(arrays, chunk_rows)
    else:
        meta, chunks = file_chunks(path, chunk_rows, profile)
    placement = meta.get("placement") if isinstance(meta.get("placement"), str) else None
    if placement is not None and placement.lower() not in known_placements():
        placement = None
    choose_method(placement, variant, orientation)  # names checked before any work
    settings = SessionSettings(
        placement=placement,
        orientation=orientation,
        variant=variant,
        startup=startup,
        analyse=False,
        with_falls=False,
        rules=[],
        filter_params=dict(params),
    )
    session = Session(_session_profile(meta, profile), settings)
    parts: list[Tracks] = []
    timing = TimingQC()
    n_rest = n_total = 0
    last: Tracks | None = None
    nav = _navigator(meta) if (collect if navigation is None else navigation) else None
    writer = None
    # One writer per recording; tracks + QC are committed as one unit (io/atomic.py), so a crash
    # or a full disk leaves the previous pair, never a new file beside an old one.
    import contextlib

    from ..io.atomic import Commit
    from ..io.lock import folder_lock

    stack = contextlib.ExitStack()
    commit = None
    if write:
        stack.enter_context(folder_lock(path, what="recording"))
        commit = stack.enter_context(Commit(path, unit="process"))
    tmp = commit.path(TRACKS_FILE) if commit is not None else None

    def take(out) -> None:
        nonlocal n_rest, n_total, last, writer
        part = out.tracks
        if part is None or not len(part):
            return
        timing.add(part.time_s)
        n_rest += int(np.count_nonzero(part.rest))
        n_total += len(part)
        last = part
        if collect:
            parts.append(part)
        if nav is not None:
            nav.add(part.time_s, out.samples.acc_m_s2, out.samples.gyr_rad_s, part.rest)
        if write:
            import pyarrow.parquet as pq

            table = part.to_table()
            if writer is None:
                writer = pq.ParquetWriter(tmp, table.schema)
            writer.write_table(table)

    try:
        for chunk in chunks:
            take(session.feed_samples(chunk.time_s, chunk.acc_m_s2, chunk.gyr_rad_s, drop_unordered=True))
            if progress is not None:
                progress(len(chunk.time_s))
        final = session.finish()
        take(final)
    except BaseException as exc:
        if writer is not None:
            writer.close()
        stack.__exit__(type(exc), exc, exc.__traceback__)
        raise
    if writer is not None:
        writer.close()
    if n_total == 0:
        stack.__exit__(FormatError, None, None)
        raise FormatError(f"{path}: the recording holds no samples")
    tracks = Tracks.concatenate(parts) if collect else None
    if write:
        try:
            qc = _qc_to_write(path, meta, timing)
            qc["method"] = dict(last.method)
            qc["rest_fraction"] = n_rest / n_total
            qc["final_pos_m"] = [float(v) for v in last.pos_m[-1]]
            qc["recording"] = str(path)
            qc["startup"] = final.qc.get("startup")
            qc["samples_dropped_time"] = int(final.qc.get("samples_dropped_time", 0))
            recorded = meta.get("profile")
            qc["profile"] = profile or (recorded.get("name") if isinstance(recorded, dict) else recorded)
            qc["navigation"] = (
                nav.finish()
                if nav is not None
                else {"status": "skipped", "messages": ["navigation not asked for (`kinetrack process --navigation`)"]}
            )
            qc.update((qc_extra(tracks) if callable(qc_extra) else qc_extra) or {})
            commit.write_json(QC_FILE, qc)
        except BaseException as exc:
            stack.__exit__(type(exc), exc, exc.__traceback__)
            raise
        stack.close()  # commits tracks.parquet + qc.json together, then releases the lock
    return tracks


def _qc_to_write(path: Path, meta: dict, timing: TimingQC) -> dict[str, Any]:
    """The QC summary with the decoder's counters taken from decoding raw.bin itself (so an
    unfinalised or damaged recording reports what the bytes hold) and the manifest check."""
    from ..io.recording_chunks import recording_qc

    qc = qc_summary(meta, None, None, timing=timing)
    if (path / "raw.bin").is_file():
        rq = recording_qc(path)
        qc["decoder"] = rq["decoder"]
        qc["integrity"] = rq["integrity"]
        qc["samples_source"] = rq["samples_source"]
        if "truncated" in rq:
            qc["truncated"] = rq["truncated"]
    return qc


def _session_profile(meta: dict, profile: str | None):
    """The device profile a processing session is built with: the re-calibration profile,
    the one embedded in the recording, or the thesis device's (the samples come decoded, so
    the profile only names the device here)."""
    if profile is not None:
        return profile
    embedded = meta.get("profile")
    if isinstance(embedded, dict):
        try:
            from ..calibrate import load_profile

            return load_profile(embedded)
        except KinetrackError:
            pass
    return "thesis-nelson2005"


def _navigator(meta: dict):
    """The recording's segmented navigation: its placement, sensor height and device ranges."""
    from ..constants import GRAVITY_M_S2
    from .nav_segments import SegmentedNavigation

    prof = meta.get("profile") if isinstance(meta.get("profile"), dict) else {}
    acc_range = (prof.get("acc") or {}).get("range_g")
    gyr_range = (prof.get("gyr") or {}).get("range_rad_s")
    placement = meta.get("placement") if isinstance(meta.get("placement"), str) else None
    height = meta.get("sensor_height_m")
    return SegmentedNavigation(
        placement,
        sensor_height_m=float(height) if isinstance(height, (int, float)) else None,
        acc_range_m_s2=None if acc_range is None else float(acc_range) * GRAVITY_M_S2,
        gyr_range_rad_s=None if gyr_range is None else float(gyr_range),
    )
