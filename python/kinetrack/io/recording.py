"""The kinetrack recording format (a directory; see docs/recording-format.md).

    raw.bin          every byte received, append-only, written before decoding
    events.jsonl     append-only session log (start/stop, rx host time + byte offset, port events)
    meta.json        format + version, device and embedded profile, placement, subject, QC, finalised
    samples.parquet  decoded + calibrated table, rebuildable from raw.bin at any time

`read_recording` reads one (an unfinalised one is decoded from raw.bin); `decode_recording`
rebuilds samples.parquet from raw.bin in chunks.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import FormatError, KinetrackError
from .recording_table import TableSink, samples_table, schema
from .recording_wire import wire_format

FORMAT_NAME = "kinetrack-recording"
FORMAT_VERSION = 1
RAW = "raw.bin"
EVENTS = "events.jsonl"
META = "meta.json"
SAMPLES = "samples.parquet"
SAMPLES_PARTIAL = "samples.parquet.partial"
DECODE_CHUNK_BYTES = 1 << 20


def utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def write_json_atomic(path: Path, obj) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=2)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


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
    return meta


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
            events.append(json.loads(line))
        except (json.JSONDecodeError, UnicodeDecodeError):
            if i == len(lines) - 1:  # no trailing newline: the write was cut short
                break
            raise FormatError(f"{p}: line {i + 1} is not JSON") from None
    return events


def check_raw(path: Path, meta: dict, events: list[dict]) -> int:
    """raw.bin must exist and hold at least every byte the meta and the log say arrived."""
    raw = Path(path) / RAW
    if not raw.is_file():
        raise FormatError(f"{path} has no {RAW}: the raw bytes of this recording are missing")
    size = raw.stat().st_size
    expected = meta.get("raw_bytes")
    if expected is not None and size < expected:
        raise FormatError(f"{raw} is truncated: {size} bytes, {META} recorded {expected}")
    seen = max((e["offset"] + e["length"] for e in events if e.get("event") == "rx"), default=0)
    if size < seen:
        raise FormatError(f"{raw} is truncated: {size} bytes, {EVENTS} logged {seen} received")
    return size


def wire_of(meta: dict) -> str:
    """The recording's wire format: meta's, else its embedded profile's, else thesis22."""
    prof = meta.get("profile") if isinstance(meta.get("profile"), dict) else {}
    return str(meta.get("wire_format") or prof.get("wire_format") or "thesis22")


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
        """(N, words) the sample words as sent: 9 uint16 fields (thesis22), 7 int16 (imu28)."""
        wf = wire_format(self.wire_format)
        return np.column_stack([self.column(f"raw_{i}") for i in range(wf.words)])

    @property
    def raw(self) -> np.ndarray:
        """(N, 9) uint16 counts as the profile reads them (`Profile.apply`); for thesis22 these
        are the words as sent, for imu28 the int16 words as offset binary (word + 32768)."""
        mid = ((self.meta.get("profile") or {}).get("adc") or {}).get("mid_scale_counts", 4096.0)
        return wire_format(self.wire_format).counts(self.words, mid)


def read_recording(path) -> Recording:
    path = Path(path)
    meta = read_meta(path)
    events = read_events(path)
    size = check_raw(path, meta, events)
    samples_file = path / SAMPLES
    info = meta.get("samples") or {}
    if samples_file.is_file() and info.get("raw_bytes") == size:
        try:
            table = pq.read_table(samples_file)
        except (pa.ArrowInvalid, OSError) as exc:
            raise FormatError(
                f"{samples_file} is truncated or not parquet ({' '.join(str(exc).split())}); "
                f"`kinetrack decode {path}` rebuilds it from {RAW}"
            ) from None
        return Recording(path, meta, table, events)
    # Crashed or never decoded: the raw bytes are the recording.
    table = _decode_to_table(path, meta)
    return Recording(path, meta, table, events, decoded_from_raw=True)


# -- decoding from raw.bin ------------------------------------------------------------------


def _iter_decoded(raw: Path, chunk_bytes: int, wire: str | None = "thesis22"):
    dec = wire_format(wire).decoder()
    with open(raw, "rb") as f:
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
    parts = [samples_table(frames, profile, md) for frames, _ in _iter_decoded(path / RAW, DECODE_CHUNK_BYTES, wire)]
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
    size = check_raw(path, meta, events)
    profile = profile_from_meta(meta)
    target = path / SAMPLES if out is None else Path(out)
    if target.is_dir():
        target = target / SAMPLES
    if not target.parent.is_dir():
        raise KinetrackError(f"output directory {target.parent} does not exist")
    tmp = target.with_name(target.name + ".decoding")
    md = table_metadata(meta)
    wire = wire_of(meta)
    sink = TableSink(tmp, md, wire)
    stats: dict = {}
    try:
        for frames, final_stats in _iter_decoded(path / RAW, chunk_bytes, wire):
            sink.write(samples_table(frames, profile, md))
            if final_stats is not None:
                stats = final_stats
        sink.close()
        if size and sink.rows == 0:
            raise FormatError(f"{path / RAW} holds {size} bytes but not one {wire} {wire_format(wire).unit}")
        os.replace(tmp, target)
    finally:
        if tmp.exists():
            tmp.unlink()
    summary = {"file": str(target), "rows": sink.rows, "raw_bytes": size, "decoded_utc": utc_now(), "qc": stats}
    if target == path / SAMPLES:
        meta["samples"] = {"file": SAMPLES, "rows": sink.rows, "raw_bytes": size, "decoded_utc": summary["decoded_utc"]}
        meta["qc"] = {**meta.get("qc", {}), **stats}
        if not meta.get("finalised"):
            meta["recovered"] = True
        write_json_atomic(path / META, meta)
    return summary
