"""The raw chunk log: every uploaded chunk's bytes, appended to segment files and fsynced before
it is acknowledged (the source of truth: any stream can be re-decoded from it). A record is
`KTC1 | u32 header length | header JSON | u32 data length | data`; the database indexes records
by (segment, position). After a crash, records past the last indexed one are found by `scan`;
a torn record at the end (the crash hit mid-write) is cut off."""

from __future__ import annotations

import json
import os
import struct
import threading
from collections.abc import Iterator
from pathlib import Path

from ..errors import KinetrackError

MAGIC = b"KTC1"
_U32 = struct.Struct("<I")


class StorageError(KinetrackError):
    """Storage failed; nothing of the request was acknowledged."""


class StorageFull(StorageError):
    """The disk (or the process's file-size limit) refused a write."""


def storage_error(exc: BaseException) -> StorageError:
    """A failed write as StorageFull when it is lack of space (ENOSPC, EFBIG, SQLite's "full"),
    else StorageError."""
    import errno

    text = str(exc).lower()
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT):
        return StorageFull(f"cannot store chunks: {exc.strerror}")
    if "full" in text or "file too large" in text or "disk i/o" in text:
        return StorageFull(f"cannot store chunks: {exc}")
    return StorageError(f"cannot store chunks: {type(exc).__name__}")


class RawLog:
    def __init__(self, directory: Path, segment_bytes: int = 256 << 20) -> None:
        self.dir = Path(directory)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.segment_bytes = segment_bytes
        self._lock = threading.Lock()
        have = sorted(int(p.stem.split("-")[1]) for p in self.dir.glob("segment-*.log"))
        self.segment = have[-1] if have else 1
        self._fd = os.open(self._path(self.segment), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
        self._readers: dict[int, int] = {}

    def _path(self, segment: int) -> Path:
        return self.dir / f"segment-{segment:06d}.log"

    def append(self, records: list[tuple[dict, bytes]]) -> list[tuple[int, int]]:
        """Write and fsync; returns each record's (segment, position). All or nothing."""
        with self._lock:
            if os.fstat(self._fd).st_size >= self.segment_bytes:
                os.fsync(self._fd)
                os.close(self._fd)
                self.segment += 1
                self._fd = os.open(self._path(self.segment), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
            start = os.fstat(self._fd).st_size
            buf = bytearray()
            where = []
            for header, data in records:
                where.append((self.segment, start + len(buf)))
                h = json.dumps(header, separators=(",", ":")).encode()
                buf += MAGIC + _U32.pack(len(h)) + h + _U32.pack(len(data)) + data
            try:
                view = memoryview(buf)
                while view:
                    n = os.write(self._fd, view)
                    view = view[n:]
                os.fsync(self._fd)
            except OSError as exc:
                try:
                    os.ftruncate(self._fd, start)
                except OSError:
                    pass
                raise storage_error(exc) from exc
            return where

    def read(self, segment: int, position: int) -> tuple[dict, bytes]:
        with open(self._path(segment), "rb") as f:
            f.seek(position)
            rec = _read_record(f)
        if rec is None:
            raise KinetrackError(f"raw log segment {segment} has no record at {position}")
        return rec[0], rec[1]

    def scan(self, after: tuple[int, int] | None) -> Iterator[tuple[int, int, dict, bytes]]:
        """Records strictly after `after` (segment, position), oldest first; a torn tail is cut."""
        segments = sorted(int(p.stem.split("-")[1]) for p in self.dir.glob("segment-*.log"))
        for seg in segments:
            if after is not None and seg < after[0]:
                continue
            with open(self._path(seg), "r+b") as f:
                pos = 0
                if after is not None and seg == after[0]:
                    f.seek(after[1])
                    first = _read_record(f)
                    if first is None:
                        continue
                    pos = f.tell()
                f.seek(pos)
                while True:
                    start = f.tell()
                    rec = _read_record(f)
                    if rec is None:
                        if rec is None and start < os.fstat(f.fileno()).st_size:
                            f.truncate(start)
                        break
                    yield seg, start, rec[0], rec[1]

    def close(self) -> None:
        with self._lock:
            os.close(self._fd)


def _read_record(f) -> tuple[dict, bytes] | None:
    head = f.read(8)
    if len(head) < 8 or head[:4] != MAGIC:
        return None
    (hl,) = _U32.unpack(head[4:])
    h = f.read(hl)
    dl_raw = f.read(4)
    if len(h) < hl or len(dl_raw) < 4:
        return None
    (dl,) = _U32.unpack(dl_raw)
    data = f.read(dl)
    if len(data) < dl:
        return None
    try:
        return json.loads(h), data
    except ValueError:
        return None
