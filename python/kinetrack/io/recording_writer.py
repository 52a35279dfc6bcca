"""Writing a recording live: raw bytes first, then the log, then the decoded table.

raw.bin and events.jsonl are written with unbuffered os.write (a SIGKILL loses nothing the
process was handed) and fsync'd at least once a second (a power cut loses at most ~1 s).
samples.parquet is written as samples.parquet.partial and renamed at finalise; after a crash
the table is rebuilt from raw.bin. raw.bin is hashed as it is written, so finalise writes the
manifest (length + sha256 of raw.bin, events.jsonl, samples.parquet) without reading it back.
The writer holds the recording's lock (`io/lock.py`) from creation to finalise: a second run
into the same folder, or a `decode` of it while live, is refused.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import time
from pathlib import Path

from ..errors import KinetrackError
from . import manifest as manifest_io
from .atomic import fsync_dir, replace_durably
from .lock import LOCK_FILE, folder_lock
from .recording import (
    EVENTS,
    FORMAT_NAME,
    FORMAT_VERSION,
    META,
    RAW,
    SAMPLES,
    SAMPLES_PARTIAL,
    table_metadata,
    utc_now,
    write_json_atomic,
)
from .recording_table import TableSink, samples_table
from .recording_wire import wire_format as wire_by_name

SYNC_INTERVAL_S = 1.0
# Rows gathered before a row group is written: large enough that the footer metadata kept for
# every row group until the file closes stays small over a week (4096 gave 4,400 groups).
TABLE_FLUSH_ROWS = 65536


def _warm_table_builder() -> None:
    """Build one small table now, at import: pyarrow imports pandas lazily on the first
    `Table.from_pydict` (≈1 s), and a recorder that stalls that long on its first chunk lets a
    live port's buffer overrun (the emulator's 4 KiB pty dropped ~400 bytes)."""
    import pyarrow as pa

    pa.Table.from_pydict({"x": [1]}, schema=pa.schema([pa.field("x", pa.int64())], metadata={"k": "v"}))


_warm_table_builder()


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


class RecordingWriter:
    def __init__(self, path, profile, *, port: str, placement: str | None = None, subject: str | None = None):
        from .. import __version__

        try:
            self.wire = wire_by_name(profile.wire_format)  # the profile says how to decode
        except KinetrackError:
            raise KinetrackError(
                f"profile {profile.name!r} uses wire format {profile.wire_format!r}, which the recorder cannot decode"
            ) from None
        self.path = Path(path)
        self._refuse_existing()
        self.path.mkdir(parents=True, exist_ok=True)
        self._lock = folder_lock(self.path, what="recording")
        self._lock.__enter__()  # released at finalise (or by the kernel if the process dies)
        try:
            self._refuse_existing(LOCK_FILE)  # another run created it between the check and the lock
        except KinetrackError:
            self._lock.__exit__(None, None, None)
            raise
        self.profile = profile
        self.t0 = time.monotonic()
        self.meta = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "kinetrack_version": __version__,
            "device": profile.name,
            "wire_format": self.wire.name,
            "profile": profile.to_dict(),
            "placement": placement,
            "subject": subject,
            "port": port,
            "start_time_utc": utc_now(),
            "stop_time_utc": None,
            "host": socket.gethostname(),
            "finalised": False,
            "raw_bytes": None,
            "samples": None,
            "qc": {},
        }
        write_json_atomic(self.path / META, self.meta)
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND | os.O_EXCL
        self._raw = os.open(self.path / RAW, flags, 0o644)
        self._events = os.open(self.path / EVENTS, flags, 0o644)
        fsync_dir(self.path)
        self.raw_bytes = 0
        self._raw_sha = hashlib.sha256()
        self.decoder = self.wire.decoder(profile)
        self._md = table_metadata(self.meta)
        self._sink = TableSink(self.path / SAMPLES_PARTIAL, self._md, self.wire.name)
        self._pending: list = []
        self._pending_rows = 0
        self.frames = 0
        self.last_chunk = None  # the newest decoded rows, for a live view
        self._rx: dict | None = None
        self._last_sync = time.monotonic()
        self.closed = False
        self.event("session_start", port=port, placement=placement, subject=subject, device=profile.name)

    def _refuse_existing(self, *ignore: str) -> None:
        p = self.path
        if p.exists() and (not p.is_dir() or any(e.name not in ignore for e in p.iterdir())):
            raise KinetrackError(
                f"{p} already exists and is not empty; choose a new output directory (nothing was overwritten)"
            )

    def host_s(self) -> float:
        return round(time.monotonic() - self.t0, 6)

    def event(self, kind: str, **fields) -> None:
        line = json.dumps({"event": kind, "utc": utc_now(), "host_s": self.host_s(), **fields})
        _write_all(self._events, (line + "\n").encode())

    def write(self, chunk: bytes) -> None:
        """Store the bytes (first), then decode them."""
        if not chunk:
            return
        _write_all(self._raw, chunk)
        self._raw_sha.update(chunk)
        if self._rx is None:
            self._rx = {"offset": self.raw_bytes, "length": 0, "first_host_s": self.host_s()}
        self._rx["length"] += len(chunk)
        self._rx["last_host_s"] = self.host_s()
        self.raw_bytes += len(chunk)
        self._add(self.decoder.feed(chunk))

    def _add(self, frames: dict) -> None:
        table = samples_table(frames, self.profile, self._md)
        n = table.num_rows
        if n:
            self.frames += n
            self.last_chunk = table
            self._pending.append(table)
            self._pending_rows += n
            if self._pending_rows >= TABLE_FLUSH_ROWS:
                self._flush_table()

    def _flush_table(self) -> None:
        import pyarrow as pa

        if self._pending:
            self._sink.write(pa.concat_tables(self._pending))
            self._pending, self._pending_rows = [], 0

    def _flush_rx(self) -> None:
        if self._rx is not None:
            self.event("rx", **self._rx)
            self._rx = None

    def tick(self, force: bool = False) -> None:
        """Call often; at most once a second it logs arrivals and syncs the files to disk."""
        now = time.monotonic()
        if force or now - self._last_sync >= SYNC_INTERVAL_S:
            self._flush_rx()
            os.fsync(self._raw)
            os.fsync(self._events)
            self._last_sync = now

    def stats(self) -> dict:
        return dict(self.decoder.stats())

    def finalise(self, **qc_extra) -> dict:
        """Decode what is left, close the table, write the final meta; returns the meta."""
        if self.closed:
            return self.meta
        self._add(self.decoder.finish())
        self._flush_table()
        self._sink.close()
        replace_durably(self.path / SAMPLES_PARTIAL, self.path / SAMPLES)
        self._flush_rx()
        stop = utc_now()
        self.event("session_stop", raw_bytes=self.raw_bytes, frames=self.frames)
        os.fsync(self._raw)
        os.fsync(self._events)
        os.close(self._raw)
        os.close(self._events)
        self.meta.update(
            {
                "stop_time_utc": stop,
                "finalised": True,
                "raw_bytes": self.raw_bytes,
                "samples": {"file": SAMPLES, "rows": self.frames, "raw_bytes": self.raw_bytes, "decoded_utc": stop},
                "qc": {**self.stats(), **qc_extra},
            }
        )
        manifest_io.write_manifest(
            self.path,
            {
                RAW: {"bytes": self.raw_bytes, "sha256": self._raw_sha.hexdigest()},
                EVENTS: manifest_io.entry(self.path / EVENTS),
                SAMPLES: manifest_io.entry(self.path / SAMPLES),
            },
        )
        write_json_atomic(self.path / META, self.meta)
        self.closed = True
        self._lock.__exit__(None, None, None)
        return self.meta
