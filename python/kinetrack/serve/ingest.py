"""Idempotent chunk ingest with group commit.

A request hands its chunk to the committer thread, which takes every chunk waiting, appends them
to the raw log with one fsync, indexes them in one transaction, and only then answers each with
the stream's highest contiguous seq (`ack_seq`). A repeated chunk (same seq, same SHA-256) is
answered `duplicate` without writing; the same seq with other bytes, or an offset that disagrees
with its neighbours, is a conflict. Out-of-order chunks are kept; a jump past the highest seq
opens a gap, recorded until the missing chunks arrive. Durable chunks go to the bus."""

from __future__ import annotations

import concurrent.futures as cf
import queue
import threading
import time
from dataclasses import dataclass, field

from ..errors import KinetrackError
from .bus import Bus, ChunkReady
from .rawlog import RawLog, StorageError, storage_error
from .storage import Storage


class ChunkConflict(KinetrackError):
    """Same seq with other bytes, or an offset that disagrees with the neighbouring chunks."""

    def __init__(self, slug: str, detail: str) -> None:
        super().__init__(detail)
        self.slug = slug


@dataclass
class StreamAck:
    """A stream's acknowledgement state; chunks above `ack_seq` are kept in `held`."""

    patient_id: str
    ack_seq: int = -1
    next_offset: int = 0  # offset just past chunk ack_seq
    max_seq: int = -1
    held: dict[int, tuple[int, int, str]] = field(default_factory=dict)  # seq → (offset, length, sha)
    recent: dict[int, tuple[int, int, str]] = field(default_factory=dict)  # last contiguous ones
    inflight: dict[int, tuple[str, cf.Future]] = field(default_factory=dict)

    def known(self, seq: int) -> tuple[int, int, str] | None:
        return self.held.get(seq) or self.recent.get(seq)

    def gaps(self) -> list[list[int]]:
        out, start = [], None
        for q in range(self.ack_seq + 1, self.max_seq + 1):
            if q not in self.held:
                start = q if start is None else start
            elif start is not None:
                out.append([start, q - 1])
                start = None
        return out


@dataclass
class _Pending:
    device_id: str
    stream: str
    seq: int
    offset: int
    sha: str
    data: bytes
    arrived: float
    future: cf.Future


RECENT_KEEP = 256
# The committer waits this long after a batch's first chunk for more: at a few hundred chunks a
# second that groups several into one fsync and one transaction (the fixed cost of a batch), for
# at most this much more acknowledgement latency.
LINGER_S = 0.002
MAX_SEQ = (1 << 31) - 1  # seq is a 32-bit column (a chunk a second: 68 years)


class Ingest:
    def __init__(
        self, storage: Storage, rawlog: RawLog, bus: Bus, max_batch: int = 512, linger_s: float = LINGER_S
    ) -> None:
        self.storage, self.rawlog, self.bus = storage, rawlog, bus
        self.max_batch, self.linger_s = max_batch, linger_s
        self._acks: dict[tuple[str, str], StreamAck] = {}
        self._lock = threading.Lock()
        self._q: queue.Queue[_Pending | None] = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="ingest-committer", daemon=True)
        self.chunks_stored = 0
        self.bytes_stored = 0

    def start(self) -> None:
        self.recover()
        self._thread.start()

    def stop(self) -> None:
        self._q.put(None)
        self._thread.join(timeout=10)

    # -- state ---------------------------------------------------------------------------------
    def ack_state(self, device_id: str, stream: str) -> StreamAck | None:
        key = (device_id, stream)
        with self._lock:
            st = self._acks.get(key)
            if st is not None:
                return st
            row = self.storage.get_stream(device_id, stream)
            if row is None:
                return None
            st = StreamAck(row["patient_id"], row["ack_seq"], row["next_offset"], row["max_seq"])
            for c in self.storage.chunks_between(device_id, stream, max(0, row["ack_seq"] - RECENT_KEEP), MAX_SEQ):
                entry = (c["byte_offset"], c["length"], c["sha256"])
                (st.held if c["seq"] > st.ack_seq else st.recent)[c["seq"]] = entry
            self._acks[key] = st
            return st

    def answer(self, device_id: str, stream: str) -> dict:
        st = self.ack_state(device_id, stream)
        if st is None:
            return {"stream": stream, "ack_seq": -1, "next_offset": 0, "gaps": []}
        with self._lock:
            return {"stream": stream, "ack_seq": st.ack_seq, "next_offset": st.next_offset, "gaps": st.gaps()}

    # -- submit (from request handlers) --------------------------------------------------------
    def submit(
        self, device_id: str, stream: str, seq: int, offset: int, sha: str, data: bytes, arrived: float
    ) -> cf.Future:
        """A future resolving to the answer dict once the chunk is durable (or a duplicate)."""
        st = self.ack_state(device_id, stream)
        if st is None:
            raise KinetrackError(f"stream {stream!r} of device {device_id!r} is not registered")
        fut: cf.Future = cf.Future()
        with self._lock:
            have = st.known(seq)
            if have is None and seq <= st.ack_seq:
                row = self.storage.get_chunk(device_id, stream, seq)
                have = None if row is None else (row["byte_offset"], row["length"], row["sha256"])
            if have is not None:
                if have[2] != sha:
                    raise ChunkConflict("chunk-conflict", f"chunk {seq} is already stored with other bytes")
                fut.set_result(self._answer_locked(st, stream, seq, "duplicate"))
                return fut
            if seq in st.inflight:
                other_sha, other = st.inflight[seq]
                if other_sha != sha:
                    raise ChunkConflict("chunk-conflict", f"chunk {seq} is being stored with other bytes")
                return other  # the same chunk twice at once: both answered when it is durable
            self._check_offset(st, seq, offset, len(data))
            st.inflight[seq] = (sha, fut)
        self._q.put(_Pending(device_id, stream, seq, offset, sha, data, arrived, fut))
        return fut

    def _check_offset(self, st: StreamAck, seq: int, offset: int, length: int) -> None:
        if seq == 0 and offset != 0:
            raise ChunkConflict("offset-conflict", f"chunk 0 must start at offset 0, not {offset}")
        expect = st.next_offset if seq - 1 == st.ack_seq else None
        prev = st.known(seq - 1)
        if prev is not None:
            expect = prev[0] + prev[1]
        if expect is not None and offset != expect:
            raise ChunkConflict("offset-conflict", f"chunk {seq} must start at offset {expect}, not {offset}")
        nxt = st.known(seq + 1)
        if nxt is not None and offset + length != nxt[0]:
            raise ChunkConflict("offset-conflict", f"chunk {seq} must end at offset {nxt[0]}, not {offset + length}")

    def _answer_locked(self, st: StreamAck, stream: str, seq: int, status: str) -> dict:
        return {"status": status, "stream": stream, "seq": seq, "ack_seq": st.ack_seq, "gaps": st.gaps()}

    # -- committer -----------------------------------------------------------------------------
    def _run(self) -> None:
        while True:
            first = self._q.get()
            if first is None:
                return
            batch = [first]
            until = time.monotonic() + self.linger_s
            while len(batch) < self.max_batch:
                try:
                    wait = until - time.monotonic()
                    nxt = self._q.get(timeout=wait) if wait > 0 else self._q.get_nowait()
                except queue.Empty:
                    break
                if nxt is None:
                    self._q.put(None)
                    break
                batch.append(nxt)
            self._commit(batch)

    def _commit(self, batch: list[_Pending], write: bool = True, where: list | None = None) -> None:
        now = time.time()
        try:
            if write:
                where = self.rawlog.append(
                    [
                        (
                            {"d": p.device_id, "s": p.stream, "q": p.seq, "o": p.offset, "h": p.sha, "t": now},
                            p.data,
                        )
                        for p in batch
                    ]
                )
            rows, updates, new_gaps, filled, ready = self._apply(batch, where, now)
            # A durable bus (JetStream) must hold the chunks before they are acknowledged: publish
            # first, so a bus failure rolls the batch back and the gateway re-sends. The in-process
            # bus hands chunks to analysis, which must not see a chunk whose index may still fail:
            # it is published after the commit.
            publish_batch = getattr(self.bus, "publish_batch", None)
            if publish_batch is not None:
                publish_batch(ready)
            self.storage.commit_chunks(rows, updates, new_gaps, filled)
        except Exception as exc:  # disk full, database error: nothing is acknowledged
            self._rollback(batch, exc)
            return
        self.chunks_stored += len(batch)
        self.bytes_stored += sum(len(p.data) for p in batch)
        answers = {}
        with self._lock:
            for p in batch:
                st = self._acks[(p.device_id, p.stream)]
                st.inflight.pop(p.seq, None)
                answers[id(p)] = self._answer_locked(st, p.stream, p.seq, "stored")
        if publish_batch is None:
            for msg in ready:
                self.bus.publish(msg)
        for p in batch:
            if not p.future.done():
                p.future.set_result(answers[id(p)])

    def _apply(self, batch, where, now):
        rows, new_gaps, filled, ready = [], [], [], []
        touched: dict[tuple[str, str], StreamAck] = {}
        with self._lock:
            for p, (seg, pos) in zip(batch, where):
                key = (p.device_id, p.stream)
                st = self._acks[key]
                p.snapshot = (st.ack_seq, st.next_offset, st.max_seq)  # type: ignore[attr-defined]
                rows.append(
                    {
                        "device_id": p.device_id,
                        "stream": p.stream,
                        "seq": p.seq,
                        "byte_offset": p.offset,
                        "length": len(p.data),
                        "sha256": p.sha,
                        "segment": seg,
                        "position": pos,
                        "received_at": now,
                    }
                )
                had_gap = st.max_seq > st.ack_seq  # chunks held above a missing one
                if p.seq > st.max_seq + 1:
                    new_gaps.append(
                        {
                            "device_id": p.device_id,
                            "stream": p.stream,
                            "from_seq": st.max_seq + 1,
                            "to_seq": p.seq - 1,
                            "detected_at": now,
                        }
                    )
                st.max_seq = max(st.max_seq, p.seq)
                st.held[p.seq] = (p.offset, len(p.data), p.sha)
                before = st.ack_seq
                while st.ack_seq + 1 in st.held:
                    q = st.ack_seq + 1
                    off, ln, sha = st.held.pop(q)
                    st.recent[q] = (off, ln, sha)
                    st.ack_seq, st.next_offset = q, off + ln
                for q in [q for q in st.recent if q < st.ack_seq - RECENT_KEEP]:
                    del st.recent[q]
                if st.ack_seq > before and had_gap:  # in-order chunks close no gap: no statement
                    filled.append({"device_id": p.device_id, "stream": p.stream, "ack_seq": st.ack_seq, "at": now})
                touched[key] = st
                ready.append(ChunkReady(p.device_id, p.stream, st.patient_id, p.seq, st.ack_seq, p.data, p.arrived))
            updates = [
                {
                    "device_id": k[0],
                    "stream": k[1],
                    "ack_seq": st.ack_seq,
                    "next_offset": st.next_offset,
                    "max_seq": st.max_seq,
                    "at": now,
                }
                for k, st in touched.items()
            ]
        return rows, updates, new_gaps, filled, ready

    def _rollback(self, batch: list[_Pending], exc: Exception) -> None:
        """Undo the in-memory effects of a batch that did not become durable."""
        with self._lock:
            for p in reversed(batch):
                st = self._acks.get((p.device_id, p.stream))
                if st is None:
                    continue
                st.inflight.pop(p.seq, None)
                snap = getattr(p, "snapshot", None)
                if snap is not None:
                    st.held.pop(p.seq, None)
                    st.recent.pop(p.seq, None)
                    st.ack_seq, st.next_offset, st.max_seq = snap
            # Contiguous chunks popped from `held` by this batch were from it (rolled back above) or
            # durable earlier; reload the stream from storage to be exact.
            for key in {(p.device_id, p.stream) for p in batch}:
                self._acks.pop(key, None)
        err = exc if isinstance(exc, StorageError) else storage_error(exc)
        for p in batch:
            if not p.future.done():
                p.future.set_exception(err)

    # -- recovery ------------------------------------------------------------------------------
    def recover(self) -> int:
        """Index raw-log records written (fsynced) but not indexed before a crash."""
        after = self.storage.last_chunk_position()
        batch, where = [], []
        for seg, pos, h, data in self.rawlog.scan(after):
            st = self.ack_state(h["d"], h["s"])
            if st is None or st.known(h["q"]) is not None:
                continue
            batch.append(_Pending(h["d"], h["s"], h["q"], h["o"], h["h"], data, time.monotonic(), cf.Future()))
            where.append((seg, pos))
        if batch:
            self._commit(batch, write=False, where=where)
        return len(batch)
