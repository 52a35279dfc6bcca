"""Turn a recording (or calibrated arrays) into `Tracks`: orientation, gyro bias, rest, velocity,
position and the "down" vector in the sensor frame, and write them as `tracks.parquet` plus a QC
summary (`qc.json`) into the recording directory.

The filters themselves live in the Rust core; this module only chooses one (by placement, later
by more), feeds it in chunks so memory stays flat for long recordings, and records which `method`
produced each column so a later reader knows what it is looking at.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import GAP_FACTOR
from ..errors import FormatError, KinetrackError
from .methods import (
    STREAM_ORIENTATIONS,
    THESIS_VARIANTS,
    stream_orientation,
    stream_orientation_of_label,
    thesis_variant,
    thesis_variant_of_label,
)

TRACKS_FILE = "tracks.parquet"
QC_FILE = "qc.json"
QC_FORMAT = "kinetrack-qc"
QC_VERSION = 1
VARIANTS = THESIS_VARIANTS  # estimate.methods
ORIENTATIONS = STREAM_ORIENTATIONS
# 64 k rows of float64 columns is a few MB: small enough for any machine, large enough that the
# per-call overhead of the binding is negligible.
DEFAULT_CHUNK_ROWS = 65536
# Seconds of samples read before filtering starts: more than the start-up calibration's window.
STARTUP_SPAN_S = 30.0
_DOWN_EARTH = np.array([0.0, 0.0, -1.0])


@dataclass
class Tracks:
    """Per-sample estimates, one row per sample (float64 unless noted).

    `down_sensor` is earth's down (ENU −z) seen from the sensor: R(q)ᵀ·[0, 0, −1], a unit vector —
    the thesis's "down" vector (Fig. 6-3). `method` names the estimator of each quantity.
    """

    time_s: np.ndarray  # (N,)
    quat: np.ndarray  # (N, 4) [w, x, y, z] sensor→ENU
    gyr_bias_rad_s: np.ndarray  # (N, 3)
    rest: np.ndarray  # (N,) bool
    vel_m_s: np.ndarray  # (N, 3) earth frame
    pos_m: np.ndarray  # (N, 3) earth frame
    down_sensor: np.ndarray  # (N, 3) unit vector in the sensor frame
    method: dict[str, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    @staticmethod
    def concatenate(parts: list[Tracks]) -> Tracks:
        if not parts:
            raise KinetrackError("no samples to concatenate")
        cat = {name: np.concatenate([getattr(p, name) for p in parts]) for name in _ARRAY_FIELDS}
        return Tracks(**cat, method=dict(parts[0].method))

    def window(self, mask: np.ndarray) -> Tracks:
        """The rows selected by a boolean mask (a moment of a long recording)."""
        return Tracks(**{name: getattr(self, name)[mask] for name in _ARRAY_FIELDS}, method=dict(self.method))

    def to_table(self):
        """A pyarrow table with one column per scalar (quat_w, vel_x_m_s, ...)."""
        import pyarrow as pa

        cols: dict[str, Any] = {"time_s": self.time_s}
        for name, (prefix, suffixes, unit) in _COLUMNS.items():
            arr = getattr(self, name)
            for i, s in enumerate(suffixes):
                cols[f"{prefix}_{s}{unit}"] = arr[:, i]
        cols["rest"] = self.rest.astype(bool)
        meta = {b"kinetrack.method": json.dumps(self.method).encode()}
        return pa.table(cols).replace_schema_metadata(meta)

    @classmethod
    def from_table(cls, table) -> Tracks:
        names = set(table.column_names)

        def col(n: str) -> np.ndarray:
            if n not in names:
                raise FormatError(f"tracks table has no column {n!r}")
            return table.column(n).to_numpy()

        arrays = {"time_s": col("time_s").astype(np.float64), "rest": col("rest").astype(bool)}
        for name, (prefix, suffixes, unit) in _COLUMNS.items():
            arrays[name] = np.column_stack([col(f"{prefix}_{s}{unit}") for s in suffixes]).astype(np.float64)
        meta = table.schema.metadata or {}
        method = json.loads(meta.get(b"kinetrack.method", b"{}"))
        return cls(**arrays, method=method)


_ARRAY_FIELDS = ("time_s", "quat", "gyr_bias_rad_s", "rest", "vel_m_s", "pos_m", "down_sensor")
# Column layout of tracks.parquet: field -> (prefix, component suffixes, unit suffix).
_COLUMNS = {
    "quat": ("quat", ("w", "x", "y", "z"), ""),
    "gyr_bias_rad_s": ("gyr_bias", ("x", "y", "z"), "_rad_s"),
    "vel_m_s": ("vel", ("x", "y", "z"), "_m_s"),
    "pos_m": ("pos", ("x", "y", "z"), "_m"),
    "down_sensor": ("down", ("x", "y", "z"), ""),
}


def down_in_sensor(quat: np.ndarray) -> np.ndarray:
    """Earth's down (ENU −z) in the sensor frame for each sensor→earth quaternion."""
    from .. import _core

    quat = np.asarray(quat, dtype=np.float64)
    conj = quat * np.array([1.0, -1.0, -1.0, -1.0])
    return _core.quat_rotate(conj, np.broadcast_to(_DOWN_EARTH, (quat.shape[0], 3)))


def choose_method(placement: str | None = None, variant: str = "fixed", orientation: str = "thesis") -> dict[str, str]:
    """Which estimator runs for a sensor placement.

    Position (velocity, displacement) comes from the thesis filter for every placement today;
    orientation, gyro bias and rest come from the thesis filter or from kinetrack's causal filter
    (`orientation="kinetrack"`). This is the single place where the choice by placement — a
    better orientation filter, ZUPT for a foot, step-and-heading for the trunk — will be made.
    """
    thesis = thesis_variant(variant)
    source = stream_orientation(orientation)
    from .position import method_for

    return {
        "orientation": source.label(thesis),
        # The per-sample displacement column stays the thesis's (the baseline); the placement's
        # drift-compensated navigation runs on the whole recording after the stream (`navigation`).
        "position": thesis.label,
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
        self._thesis = _core.ThesisFilter(variant=variant.name, **params)
        self._orient = source.make_filter() if source.make_filter is not None else None

    def get_state(self) -> dict:
        state = {"thesis": self._thesis.get_state()}
        if self._orient is not None:
            state["orientation"] = self._orient.get_state()
        return state

    def set_state(self, state: dict) -> None:
        self._thesis.set_state(state["thesis"])
        if self._orient is not None:
            self._orient.set_state(state["orientation"])

    def run(self, time_s: np.ndarray, acc_m_s2: np.ndarray, gyr_rad_s: np.ndarray) -> Tracks:
        args = (
            np.ascontiguousarray(time_s, dtype=np.float64),
            np.ascontiguousarray(acc_m_s2, dtype=np.float64),
            np.ascontiguousarray(gyr_rad_s, dtype=np.float64),
        )
        out = self._thesis.run(*args)
        orient = out if self._orient is None else self._orient.run(*args)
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
    variant: str = "fixed",
    placement: str | None = None,
    startup: bool = True,
    orientation: str = "thesis",
    **params: Any,
) -> Tracks:
    """Tracks from calibrated arrays in memory (a simulation, a test, a notebook)."""
    method = choose_method(placement, variant, orientation)
    if startup:
        params = {**params, **startup_params(time_s, acc_m_s2, gyr_rad_s, variant, params)[0]}
    return TrackEstimator(method, **params).run(time_s, acc_m_s2, gyr_rad_s)


# --- recordings -----------------------------------------------------------------------------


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


# An interval longer than GAP_FACTOR (kinetrack.constants: the core decoder's 1.5) median
# intervals is a gap (lost frames, a disconnect), not jitter: one lost frame (2×) is a gap here as
# in the decoder's counters.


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


def _slices(arrays: RecordingArrays, chunk_rows: int) -> Iterator[RecordingArrays]:
    for sl in _chunks(arrays.time_s.shape[0], chunk_rows):
        yield RecordingArrays(arrays.time_s[sl], arrays.acc_m_s2[sl], arrays.gyr_rad_s[sl], meta=arrays.meta)


def _file_chunks(path: Path, chunk_rows: int, profile: str | None) -> tuple[dict, Iterator[RecordingArrays]]:
    """The recording's meta and its samples as `RecordingArrays` chunks, read lazily."""
    from ..io.recording_chunks import iter_samples, open_meta

    open_recording_checks(path)
    meta, _ = open_meta(path)
    cal = None
    if profile is not None:
        from ..calibrate import load_profile

        cal = load_profile(profile)
    return meta, (arrays_from_table(t, meta, cal) for t in iter_samples(path, chunk_rows))


def open_recording_checks(path: Path) -> None:
    if not path.exists():
        raise FormatError(f"{path}: no such recording directory")
    if not path.is_dir():
        raise FormatError(f"{path}: not a recording (expected a directory with meta.json)")


def process_recording(
    path: str | Path,
    variant: str = "fixed",
    profile: str | None = None,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    write: bool = True,
    startup: bool = True,
    orientation: str = "thesis",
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
        meta, chunks = arrays.meta, _slices(arrays, chunk_rows)
    else:
        meta, chunks = _file_chunks(path, chunk_rows, profile)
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
            nav.add(part.time_s, out.samples.acc_m_s2, out.samples.gyr_rad_s)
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


def read_tracks(path: str | Path) -> Tracks:
    """Tracks written by `process_recording` (a recording directory or the parquet file)."""
    import pyarrow.parquet as pq

    path = Path(path)
    file = path / TRACKS_FILE if path.is_dir() else path
    if not file.is_file():
        raise FormatError(f"{file}: no tracks; run `kinetrack process` on the recording first")
    from ..io.atomic import check_output

    check_output(file)  # only the tracks its commit listed, byte for byte
    try:
        table = pq.read_table(file)
    except Exception as exc:  # pyarrow raises several types for a damaged file
        raise FormatError(f"{file}: not a readable parquet file ({exc})") from None
    return Tracks.from_table(table)


def read_qc(path: str | Path) -> dict[str, Any]:
    file = Path(path) / QC_FILE
    if not file.is_file():
        raise FormatError(f"{file}: no QC summary; run `kinetrack process` first")
    from ..io.atomic import check_output

    check_output(file)
    return json.loads(file.read_text())
