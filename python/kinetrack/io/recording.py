"""The kinetrack recording format (a directory; see docs/recording-format.md).

    raw.bin          every byte received, append-only, written before decoding
    events.jsonl     append-only session log (start/stop, rx host time + byte offset, port events)
    meta.json        format + version, device and embedded profile, placement, subject, QC, finalised
    samples.parquet  decoded + calibrated table, rebuildable from raw.bin at any time

`read_recording` reads one (an unfinalised one is decoded from raw.bin); `decode_recording`
rebuilds samples.parquet from raw.bin in chunks.

A finalised recording also has manifest.json (length + sha256 of raw.bin, events.jsonl,
samples.parquet; `io/manifest.py`). samples.parquet is used only when it is the table of exactly
the raw bytes on disk (the manifest verifies, or for a recording without one, its recorded raw
length matches); otherwise — and when its page checksums fail — the samples come from decoding
raw.bin, so damage to the table costs nothing and damage to raw.bin shows in the decoder's QC.
"""

from __future__ import annotations

import contextlib
import json
import os
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import FormatError
from . import manifest as manifest_io
from .atomic import atomic_path, write_json_atomic
from .lock import folder_lock
from .outputs import open_raw, output_file
from .recording_table import READ_OPTIONS, TableSink, samples_table, schema
from .recording_wire import DEFAULT_FORMAT, wire_format

FORMAT_NAME = "kinetrack-recording"
FORMAT_VERSION = 1
RAW = "raw.bin"
EVENTS = "events.jsonl"
META = "meta.json"
SAMPLES = "samples.parquet"
SAMPLES_PARTIAL = "samples.parquet.partial"
# Names earlier versions left behind after a crash; removed by the next `decode` (under the lock).
STALE = (SAMPLES_PARTIAL, "samples.parquet.decoding", "meta.json.tmp")
DECODE_CHUNK_BYTES = 1 << 20


def utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def table_metadata(meta: dict) -> dict[str, str]:
    return {
        "kinetrack.format": FORMAT_NAME,
        "kinetrack.version": str(FORMAT_VERSION),
        "kinetrack.device": str(meta.get("device", "")),
    }


# -- reading ------------------------------------------------------------------------------


def read_meta(path: Path) -> dict:
    path = Path(path)
    if not path.exists():
        raise FormatError(f"{path} does not exist")
    if not path.is_dir():
        raise FormatError(f"{path} is not a recording directory")
    meta_path = path / META
    if not meta_path.is_file():
        raise FormatError(f"{path} is not a kinetrack recording (no {META})")
    try:
        meta = json.loads(meta_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise FormatError(f"{meta_path} is truncated or not JSON ({exc.msg if hasattr(exc, 'msg') else exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise FormatError(f"{meta_path} is not a {FORMAT_NAME} meta file")
    if meta.get("version") != FORMAT_VERSION:
        raise FormatError(
            f"{path}: unknown {FORMAT_NAME} version {meta.get('version')!r} "
            f"(this kinetrack reads version {FORMAT_VERSION})"
        )
    problem = meta_problem(meta)
    if problem:
        raise FormatError(f"{meta_path}: {problem}")
    return meta


def _count(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


# meta.json's fields: name -> (test, what it must be). Absent optional fields are fine.
META_SCHEMA = {
    "finalised": (lambda v: isinstance(v, bool), "true or false"),
    "raw_bytes": (lambda v: v is None or _count(v), "null or a byte count ≥ 0"),
    "device": (lambda v: v is None or isinstance(v, str), "a profile name"),
    "wire_format": (lambda v: v is None or isinstance(v, str), "a wire format name"),
    "profile": (lambda v: v is None or isinstance(v, (dict, str)), "an embedded profile (object)"),
    "placement": (lambda v: v is None or isinstance(v, str), "null or a placement name"),
    "subject": (lambda v: v is None or isinstance(v, str), "null or a subject id"),
    "start_time_utc": (lambda v: v is None or isinstance(v, str), "an ISO 8601 UTC time"),
    "stop_time_utc": (lambda v: v is None or isinstance(v, str), "null or an ISO 8601 UTC time"),
    "qc": (lambda v: v is None or isinstance(v, dict), "an object of counters"),
    "samples": (
        lambda v: v is None or (isinstance(v, dict) and _count(v.get("rows", 0)) and _count(v.get("raw_bytes", 0))),
        "null or {file, rows, raw_bytes, decoded_utc} with counts ≥ 0",
    ),
}


def meta_problem(meta: dict) -> str | None:
    """What is wrong with meta.json's fields (None if nothing): a hand-written schema check, so
    a malformed field is a one-line error, not a traceback deep in a reader."""
    for name, (ok, want) in META_SCHEMA.items():
        if name in meta and not ok(meta[name]):
            return f"field {name!r} is {meta[name]!r}; it must be {want}"
    return None


def event_problem(event) -> str | None:
    """What is wrong with one events.jsonl entry (None if nothing)."""
    if not isinstance(event, dict) or not isinstance(event.get("event"), str):
        return "not an object with an 'event' name"
    if event["event"] == "rx" and not (_count(event.get("offset")) and _count(event.get("length"))):
        return "an rx event needs byte counts 'offset' and 'length' ≥ 0"
    return None


def read_events(path: Path) -> list[dict]:
    """The session log; a last line cut by a crash is ignored, garbage elsewhere is an error."""
    p = Path(path) / EVENTS
    if not p.exists():
        return []
    lines = p.read_bytes().split(b"\n")
    events = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            event = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            if i == len(lines) - 1:  # no trailing newline: the write was cut short
                break
            raise FormatError(f"{p}: line {i + 1} is not JSON") from None
        problem = event_problem(event)
        if problem:
            raise FormatError(f"{p}: line {i + 1}: {problem}")
        events.append(event)
    return events


def raw_shortfall(path: Path, meta: dict, events: list[dict]) -> dict | None:
    """How much shorter raw.bin is than the meta and the log say arrived (a file cut after
    recording: a copy stopped early, a full disk, a bad sector), or None when it is whole."""
    raw = Path(path) / RAW
    if not raw.is_file():
        raise FormatError(f"{path} has no {RAW}: the raw bytes of this recording are missing")
    size = raw.stat().st_size
    expected = meta.get("raw_bytes")
    if isinstance(expected, int) and size < expected:
        return {"raw_bytes": size, "expected_bytes": expected, "missing_bytes": expected - size, "per": META}
    seen = max((e["offset"] + e["length"] for e in events if e.get("event") == "rx"), default=0)
    if size < seen:
        return {"raw_bytes": size, "expected_bytes": seen, "missing_bytes": seen - size, "per": EVENTS}
    return None


def truncation_message(path: Path, cut: dict) -> str:
    return (
        f"{Path(path) / RAW} is truncated: {cut['raw_bytes']} bytes, {cut['per']} "
        f"{'recorded' if cut['per'] == META else 'logged'} {cut['expected_bytes']} received"
    )


def check_raw(path: Path, meta: dict, events: list[dict], strict: bool = False) -> int:
    """The size of raw.bin, which must exist. A truncated raw.bin costs the samples it lost,
    not the recording: readers go on (the QC reports it, `recording_chunks.recording_qc`);
    with `strict` (rebuilding samples.parquet, which may hold more than the bytes left) it
    is refused."""
    cut = raw_shortfall(path, meta, events)
    if cut is not None and strict:
        raise FormatError(
            truncation_message(path, cut) + "; not rebuilding samples.parquet from fewer bytes "
            "(`kinetrack process`/`report` still read it and report the loss)"
        )
    return (Path(path) / RAW).stat().st_size


def wire_of(meta: dict) -> str:
    """The recording's wire format: meta's, else its embedded profile's, else the registry's
    default (a version-1 recording from before the field)."""
    prof = meta.get("profile") if isinstance(meta.get("profile"), dict) else {}
    return str(meta.get("wire_format") or prof.get("wire_format") or DEFAULT_FORMAT)


def profile_from_meta(meta: dict):
    """The profile embedded at recording time (so re-decoding never depends on a changed file)."""
    from ..calibrate import load_profile

    embedded = meta.get("profile")
    if not isinstance(embedded, dict):
        raise FormatError("meta.json embeds no device profile")
    return load_profile(embedded)


@dataclass
class Recording:
    path: Path
    meta: dict
    samples: pa.Table
    events: list[dict] = field(default_factory=list)
    decoded_from_raw: bool = False

    @property
    def finalised(self) -> bool:
        return bool(self.meta.get("finalised"))

    def column(self, name: str) -> np.ndarray:
        return self.samples.column(name).to_numpy()

    def vectors(self, prefix: str, suffix: str) -> np.ndarray:
        """(N, 3) float64, e.g. vectors("acc", "m_s2")."""
        return np.column_stack([self.column(f"{prefix}_{a}_{suffix}") for a in "xyz"])

    @property
    def wire_format(self) -> str:
        return wire_of(self.meta)

    @property
    def words(self) -> np.ndarray:
        """(N, words) the sample words as sent (the wire format's `raw_*` columns)."""
        wf = wire_format(self.wire_format)
        return np.column_stack([self.column(f"raw_{i}") for i in range(wf.words)])

    @property
    def raw(self) -> np.ndarray:
        """(N, 9) uint16 counts as the profile reads them (`Profile.apply`): the words plus the
        format's count offset (int16 words as offset binary, word + 32768)."""
        mid = ((self.meta.get("profile") or {}).get("adc") or {}).get("mid_scale_counts", 4096.0)
        return wire_format(self.wire_format).counts(self.words, mid)


def integrity(path: Path, meta: dict, size: int) -> dict:
    """The manifest check and whether samples.parquet may be used: {"manifest": verify(...),
    "samples_trusted": bool, "reason": why not}."""
    path = Path(path)
    report = manifest_io.verify(path)
    info = meta.get("samples") or {}
    samples_ok = (path / SAMPLES).is_file() and info.get("raw_bytes") == size
    reason = None if samples_ok else "samples.parquet absent or not of these raw bytes"
    if report["status"] != "absent":
        bad = {k: v for k, v in report["files"].items() if v != "ok" and k in (RAW, SAMPLES)}
        whole = (manifest_io.read_manifest(path) or {}).get(RAW, {}).get("bytes")
        if set(bad) == {RAW} and isinstance(whole, int) and size < whole and info.get("raw_bytes") == whole:
            # raw.bin was cut after finalise, and the verified table is of all its bytes: the
            # table is the better source (nothing that was recorded is lost).
            samples_ok, reason = True, None
        elif bad:
            samples_ok, reason = False, "; ".join(f"{k}: {v}" for k, v in bad.items())
    return {"manifest": report, "samples_trusted": samples_ok, "reason": reason}


def read_samples_file(samples_file: Path) -> pa.Table:
    """samples.parquet with its page checksums verified (FormatError if damaged)."""
    try:
        return pq.read_table(samples_file, **READ_OPTIONS)
    except (pa.ArrowInvalid, OSError) as exc:
        raise FormatError(f"{samples_file} is damaged ({' '.join(str(exc).split())})") from None


def read_recording(path) -> Recording:
    path = Path(path)
    meta = read_meta(path)
    events = read_events(path)
    size = check_raw(path, meta, events)
    if integrity(path, meta, size)["samples_trusted"]:
        try:
            return Recording(path, meta, read_samples_file(path / SAMPLES), events)
        except FormatError:
            pass  # a damaged table costs nothing: the raw bytes are the recording
    # Crashed, never decoded, or a damaged table: the raw bytes are the recording.
    table = _decode_to_table(path, meta)
    return Recording(path, meta, table, events, decoded_from_raw=True)


# -- decoding from raw.bin ------------------------------------------------------------------


def _iter_decoded(raw: Path, chunk_bytes: int, wire: str | None, profile=None):
    dec = wire_format(wire).decoder(profile)
    with open_raw(raw) as f:
        while True:
            chunk = f.read(chunk_bytes)
            if not chunk:
                break
            yield dec.feed(chunk), None
    yield dec.finish(), dict(dec.stats())


def _decode_to_table(path: Path, meta: dict) -> pa.Table:
    profile = profile_from_meta(meta)
    md = table_metadata(meta)
    wire = wire_of(meta)
    parts = [
        samples_table(frames, profile, md) for frames, _ in _iter_decoded(path / RAW, DECODE_CHUNK_BYTES, wire, profile)
    ]
    parts = [t for t in parts if t.num_rows] or [schema(md, wire).empty_table()]
    return pa.concat_tables(parts)


def decode_recording(path, out=None, chunk_bytes: int = DECODE_CHUNK_BYTES) -> dict:
    """Rebuild the sample table from raw.bin alone, chunk by chunk (memory stays flat).

    Writes `out` (default DIR/samples.parquet) atomically: a failure leaves any previous table in
    place. When writing into the recording, meta.json's QC counters are updated. Returns a summary.
    """
    path = Path(path)
    meta = read_meta(path)
    events = read_events(path)
    size = check_raw(path, meta, events, strict=True)
    profile = profile_from_meta(meta)
    target = path / SAMPLES if out is None else Path(out)
    if target.is_dir():
        target = target / SAMPLES
    into_recording = os.path.realpath(target) == os.path.realpath(path / SAMPLES)
    output_file(target, inputs=[path], allow=(SAMPLES,) if into_recording else ())
    md = table_metadata(meta)
    wire = wire_of(meta)
    check = manifest_io.verify(path, (RAW,))
    stats: dict = {}
    # Writing into the recording: one writer at a time (a live `record` holds this lock too).
    lock = folder_lock(path, what="recording") if into_recording else contextlib.nullcontext()
    with lock:
        if into_recording:
            for name in STALE:
                with contextlib.suppress(FileNotFoundError):
                    (path / name).unlink()
        with atomic_path(target) as tmp:
            sink = TableSink(tmp, md, wire)
            for frames, final_stats in _iter_decoded(path / RAW, chunk_bytes, wire, profile):
                sink.write(samples_table(frames, profile, md))
                if final_stats is not None:
                    stats = final_stats
            sink.close()
            if size and sink.rows == 0:
                raise FormatError(f"{path / RAW} holds {size} bytes but not one {wire} {wire_format(wire).unit}")
        summary = {
            "file": str(target),
            "rows": sink.rows,
            "raw_bytes": size,
            "decoded_utc": utc_now(),
            "qc": stats,
            "manifest": check,
        }
        if into_recording:
            meta["samples"] = {
                "file": SAMPLES,
                "rows": sink.rows,
                "raw_bytes": size,
                "decoded_utc": summary["decoded_utc"],
            }
            meta["qc"] = {**meta.get("qc", {}), **stats}
            if not meta.get("finalised"):
                meta["recovered"] = True
            write_json_atomic(path / META, meta)
            manifest_io.update_manifest(path, SAMPLES)
    return summary
