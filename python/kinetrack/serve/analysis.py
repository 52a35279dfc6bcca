"""Live analysis: one streaming `Session` per (device, stream), run by a small pool of worker
threads. A stream always belongs to the same worker (hash of its key), so its chunks are
analysed strictly in seq order while other streams proceed on the other workers; ingest never
waits for analysis (it only publishes `ChunkReady`).

Each chunk's outputs (epochs, events, days, completeness, alerts) are stored in one transaction,
and every `checkpoint_every_s` together with the session state and the seq it covers. After a
restart a stream resumes from its checkpoint and re-analyses the chunks after it: derived rows
are upserted and alerts inserted by their idempotency key, so nothing is lost or doubled.

The session raises the fast rules' alerts (a fall) as soon as the detector decides, and the
other rules' once their observations are final (its settle time, shortened here for live use)."""

from __future__ import annotations

import logging
import queue
import random
import threading
import time
import zlib
from collections import deque
from datetime import datetime
from zoneinfo import ZoneInfo

import numpy as np

from ..analyse.rules import Observation
from ..session import Session, dump_state, load_state
from .bus import ChunkNotDelivered, ChunkReady
from .config import ServeConfig
from .live import (
    POSTURES,
    load_rules,
    now_values,
    plain,
    session_settings,
)
from .rawlog import RawLog
from .storage import Storage
from .storage.base import canonical_json

log = logging.getLogger("kinetrack.serve.analysis")

MAX_FEED_BYTES = 1 << 16  # a live stream behind by a few chunks is fed them at once, up to this size
# A stream with more than this many acknowledged bytes waiting is catching up — a gateway's
# backlog (≈ 90 s of 100-Hz imu28; a live stream a few seconds behind is fed up to MAX_FEED_BYTES
# at once instead): it is analysed in the backlog lane, in pieces of BACKLOG_PIECE_BYTES
# (≈ 12 s of 100-Hz imu28, a few ms of CPU), only while no live stream waits on any worker, or
# once it has been held back BACKLOG_MAX_DEFER_S (so it progresses under load).
BACKLOG_BYTES = 1 << 18
BACKLOG_PIECE_BYTES = 1 << 15
BACKLOG_MAX_DEFER_S = 0.02
UNKNOWN_CHUNK_BYTES = 1 << 16  # a chunk known only by its seq (after a restart) counts as this big


class StreamWorker:
    """The analysis state of one stream (lives on one worker thread)."""

    def __init__(self, pool: AnalysisPool, device_id: str, stream: str) -> None:
        self.pool, self.device_id, self.stream = pool, device_id, stream
        st = pool.storage
        srow = st.get_stream(device_id, stream)
        self.patient_id = srow["patient_id"]
        patient = st.get_patient(self.patient_id) or {}
        self.tz = ZoneInfo(patient.get("tz") or "UTC")
        self.start_utc = srow["start_utc"] if srow["start_utc"] is not None else srow["created_at"]
        ck = st.load_checkpoint(device_id, stream)
        if ck is not None:
            state = load_state(ck["state"])
            self.session = Session.from_state(state["session"], rules=load_rules(pool.config.rules))
            w = state["worker"]
            self.seq = int(ck["seq"])
            self.received_s = {str(k): float(v) for k, v in w["received_s"].items()}
            self.nonwear_since = w.get("nonwear_since")
        else:
            self.session = Session(
                profile=srow["profile"],
                settings=session_settings(patient, self.start_utc, load_rules(pool.config.rules)),
            )
            self.seq = -1
            self.received_s: dict[str, float] = {}
            self.nonwear_since = None
        # A random phase: streams started together (a server restart) do not all checkpoint at once.
        self.checkpointed_at = time.monotonic() - random.random() * pool.config.checkpoint_every_s
        self.checkpointed_seq = self.seq  # the seq the stored checkpoint covers
        self.pending: dict[int, bytes | None] = {}
        self.pending_bytes = 0  # bytes carried in `pending`
        self.last_piece_bytes = 0  # bytes fed by the latest `step`
        # [seq, bytes, offset fed] of a chunk being fed in slices (a backlog's big chunk); the
        # session state is checkpointed only between chunks, never inside one.
        self.partial: list | None = None
        self.arrived: dict[int, float] = {}
        self.fed_at: tuple[float, float] | None = None  # wall clock of the latest feed: began, session done
        self.arrived_at: float | None = None  # wall clock the newest analysed chunk's upload arrived
        self.ack_seq = -1
        self._touched_days: dict[str, float] = {}
        self._stored_days: dict[str, float] = {}

    # -- time ----------------------------------------------------------------------------------
    def utc(self, time_s: float) -> float:
        return float(self.start_utc + time_s)

    def local_day(self, utc: float) -> str:
        return datetime.fromtimestamp(utc, self.tz).date().isoformat()

    # -- feeding -------------------------------------------------------------------------------
    def note(self, msg: ChunkReady) -> None:
        """Take a chunk's notification (its bytes, if carried); analysis happens in `step`."""
        if msg.seq > self.seq and (msg.data is not None or msg.seq not in self.pending):
            self.pending_bytes += len(msg.data or b"") - len(self.pending.get(msg.seq) or b"")
            self.pending[msg.seq] = msg.data
            if msg.arrived_monotonic:
                self.arrived[msg.seq] = msg.arrived_monotonic
        self.ack_seq = max(self.ack_seq, msg.ack_seq)

    def catching_up(self) -> bool:
        """True while the stream is a backlog: more than BACKLOG_BYTES acknowledged and not yet
        analysed (a live 1-s chunk is a few KiB; a chunk known only by its seq counts as
        UNKNOWN_CHUNK_BYTES)."""
        waiting = self.ack_seq - self.seq
        rest = len(self.partial[1]) - self.partial[2] if self.partial is not None else 0
        if waiting <= 0 and not rest:
            return False
        carried = sum(1 for d in self.pending.values() if d is not None)
        unknown = max(0, waiting - carried - (self.partial is not None))
        return self.pending_bytes + rest + unknown * UNKNOWN_CHUNK_BYTES > BACKLOG_BYTES

    def _take(self, q: int) -> bytes | None:
        data = self.pending.pop(q, None)
        if data is not None:
            self.pending_bytes -= len(data)
            return data
        try:
            return self.pool.read_chunk(self.device_id, self.stream, q)
        except ChunkNotDelivered:  # the bus redelivers it; analysis goes on from there
            return None

    def step(self, max_bytes: int = MAX_FEED_BYTES) -> bool:
        """Analyse one piece (the next contiguous chunks, up to `max_bytes`; a chunk bigger
        than that is fed in slices of `max_bytes`, its seq done with the last); True if more
        acknowledged chunks are waiting."""
        q = self.seq + 1
        if self.partial is None and q <= self.ack_seq:
            nxt = self.pending.get(q)
            if nxt is not None and len(nxt) > max_bytes:
                self.partial = [q, self._take(q), 0]
        if self.partial is not None:
            q, data, off = self.partial
            piece = data[off : off + max_bytes]
            self.partial[2] = off + len(piece)
            done = self.partial[2] >= len(data)
            if done:
                self.partial = None
            self.last_piece_bytes = len(piece)
            self.feed([q] if done else [], piece)
            return self.seq < self.ack_seq or self.partial is not None
        seqs, parts, size = [], [], 0
        missing = False
        while q <= self.ack_seq and size < max_bytes:
            data = self._take(q)
            if data is None:
                missing = True
                break
            seqs.append(q)
            parts.append(data)
            size += len(data)
            q += 1
        if seqs:
            self.last_piece_bytes = size
            self.feed(seqs, b"".join(parts))
        return self.seq < self.ack_seq and not missing

    def offer(self, msg: ChunkReady) -> None:
        """Note and analyse everything acknowledged (one stream alone, e.g. in tests)."""
        self.note(msg)
        while self.step():
            pass

    def feed(self, seqs: list[int], data: bytes) -> None:
        now = time.time()
        out = self.session.feed_bytes(data)
        self.fed_at = (now, time.time())
        epochs, events, days, alerts = [], [], [], []
        if out.samples is not None and len(out.samples):
            self._count_received(out.samples.time_s)
        for o in out.observations:
            utc = self.utc(o.time_s)
            if o.kind in ("enmo_epoch", "posture_epoch"):
                epochs.append(
                    {
                        "patient_id": self.patient_id,
                        "kind": o.kind,
                        "time_utc": utc,
                        "device_id": self.device_id,
                        "time_s": float(o.time_s),
                        "epoch_s": float(o.data.get("epoch_s", 0.0)),
                        "data": canonical_json(plain(o.data)),
                    }
                )
                self._track_wear(o, utc)
            elif o.kind in ("event", "bout"):
                kind = str(o.data.get("kind", "event")) if o.kind == "event" else "bout"
                events.append(
                    {
                        "patient_id": self.patient_id,
                        "device_id": self.device_id,
                        "kind": kind,
                        "time_utc": utc,
                        "time_s": float(o.time_s),
                        "data": canonical_json(plain(o.data)),
                    }
                )
            elif o.kind == "day":
                days.append(
                    {
                        "patient_id": self.patient_id,
                        "day": self.local_day(utc - 1.0),
                        "data": canonical_json(plain(o.data)),
                        "updated_at": now,
                    }
                )
        for a in out.alerts:
            alerts.append(
                self.pool.alert_row(
                    self.patient_id,
                    self.device_id,
                    a.rule,
                    a.severity,
                    a.message,
                    self.utc(a.time_s),
                    float(a.time_s),
                    plain(a.data),
                    now,
                )
            )
        for a in self.pool.health_alerts(self, now):
            alerts.append(a)
        if seqs:
            self.seq = seqs[-1]
        checkpoint = None
        if self.partial is None and time.monotonic() - self.checkpointed_at >= self.pool.config.checkpoint_every_s:
            checkpoint = self._checkpoint(now)
        # Completeness is a running count in the (checkpointed) worker state: written with each
        # checkpoint, when a new day starts, and with any other rows — not as a transaction of its own.
        new_day = any(d not in self._stored_days for d in self._touched_days)
        completeness = []
        if checkpoint is not None or new_day or epochs or events or days or alerts:
            completeness = [
                {"patient_id": self.patient_id, "day": d, "received_s": v}
                for d, v in self.received_s.items()
                if self._stored_days.get(d) != v
            ]
        new = []
        if completeness or epochs or events or days or alerts or checkpoint is not None:
            new = self.pool.storage.store_outputs(
                epochs=epochs, events=events, days=days, completeness=completeness, alerts=alerts, checkpoint=checkpoint
            )
            self._stored_days.update({c["day"]: c["received_s"] for c in completeness})
        if checkpoint is not None:
            self.checkpointed_at, self.checkpointed_seq = time.monotonic(), self.seq
        self.pool.after_chunk(self, seqs, out, new, epochs)

    def _checkpoint(self, now: float) -> dict:
        state = {
            "session": self.session.get_state(),
            "worker": {"received_s": dict(self.received_s), "nonwear_since": self.nonwear_since},
        }
        return {
            "device_id": self.device_id,
            "stream": self.stream,
            "seq": self.seq,
            "state": dump_state(state),
            "updated_at": now,
        }

    def checkpoint_now(self) -> None:
        while self.partial is not None:  # a checkpoint covers whole chunks: finish the one in slices
            self.step(MAX_FEED_BYTES)
        ck = self._checkpoint(time.time())
        self.pool.storage.store_outputs(epochs=[], events=[], days=[], completeness=[], alerts=[], checkpoint=ck)
        self.checkpointed_at, self.checkpointed_seq = time.monotonic(), self.seq

    def _count_received(self, t: np.ndarray) -> None:
        self._touched_days = {}
        if len(t) < 2:
            dt = 0.01
        else:
            dt = float(np.median(np.diff(t)))
        utc0 = self.utc(float(t[0]))
        day = self.local_day(utc0)
        end_day = self.local_day(self.utc(float(t[-1])))
        if day == end_day:
            self.received_s[day] = self.received_s.get(day, 0.0) + len(t) * dt
            self._touched_days[day] = self.received_s[day]
            return
        for ti in t:
            d = self.local_day(self.utc(float(ti)))
            self.received_s[d] = self.received_s.get(d, 0.0) + dt
            self._touched_days[d] = self.received_s[d]

    def _track_wear(self, o: Observation, utc: float) -> None:
        if o.kind != "enmo_epoch":
            return
        if o.data.get("nonwear"):
            if self.nonwear_since is None:
                self.nonwear_since = utc
        else:
            self.nonwear_since = None


class AnalysisPool:
    def __init__(self, config: ServeConfig, storage: Storage, rawlog: RawLog, events) -> None:
        self.config, self.storage, self.rawlog, self.events = config, storage, rawlog, events
        n = max(1, int(config.analysis_workers))
        self._queues: list[queue.Queue] = [queue.Queue() for _ in range(n)]
        self._workers: dict[tuple[str, str], StreamWorker] = {}
        self._threads = [
            threading.Thread(target=self._run, args=(q,), name=f"analysis-{i}", daemon=True)
            for i, q in enumerate(self._queues)
        ]
        self.latency_s: deque[tuple[float, str]] = deque(maxlen=500_000)  # (arrival → analysed s, patient)
        self.chunks_analysed = 0
        self.errors = 0
        self.status: dict[str, dict] = {}  # patient id → live status
        self._live_waiting = [0] * n  # per worker thread: its live streams ready (the others read it)

    def start(self) -> None:
        for t in self._threads:
            t.start()
        self.resume_all()

    def stop(self) -> None:
        for q in self._queues:
            q.put(None)
        for t in self._threads:
            t.join(timeout=30)

    def submit(self, msg: ChunkReady) -> None:
        key = f"{msg.device_id}\n{msg.stream}".encode()
        self._queues[zlib.crc32(key) % len(self._queues)].put(msg)

    def backlog(self) -> int:
        return sum(q.qsize() for q in self._queues)

    def resume_all(self) -> None:
        """Analyse what was acknowledged but not analysed before the last stop (or crash)."""
        for s in self.storage.list_streams():
            ck = self.storage.load_checkpoint(s["device_id"], s["stream"])
            if s["ack_seq"] > (ck["seq"] if ck else -1):
                self.submit(
                    ChunkReady(s["device_id"], s["stream"], s["patient_id"], s["ack_seq"], s["ack_seq"], None, 0.0)
                )

    def read_chunk(self, device_id: str, stream: str, seq: int) -> bytes:
        row = self.storage.get_chunk(device_id, stream, seq)
        return self.rawlog.read(row["segment"], row["position"])[1]

    def _run(self, q: queue.Queue) -> None:
        """Two lanes per worker thread, each round robin over its streams: every message
        waiting is noted first, then one piece of the stream whose turn it is; a stream with
        more to do goes to the back of its lane. A stream catching up (`catching_up`: a backlog)
        is in the backlog lane, whose small pieces run only while no live stream waits on any
        worker (the threads share one interpreter lock, so a backlog anywhere slows live work
        everywhere), or once held back BACKLOG_MAX_DEFER_S. A live chunk so waits for at most
        one small backlog piece, however long another patient's backlog is. Streams someone
        watches live (`wants_live`) take their turn first."""
        me = self._queues.index(q)
        live: dict[tuple[str, str], None] = {}  # insertion-ordered: the turn order
        backlog: dict[tuple[str, str], None] = {}
        deferred_since: float | None = None
        every_s = max(0.05, float(self.config.checkpoint_every_s))
        swept_at = time.monotonic()
        while True:
            if time.monotonic() - swept_at >= every_s:
                self.checkpoint_idle(q)
                swept_at = time.monotonic()
            msgs = []
            if not live and not backlog:
                try:
                    msgs.append(q.get(timeout=every_s))
                except queue.Empty:
                    continue
            elif not live and self._live_elsewhere(me):
                # Only a backlog here while live work waits on another worker: give way briefly.
                deferred_since = deferred_since or time.monotonic()
                if time.monotonic() - deferred_since < BACKLOG_MAX_DEFER_S:
                    try:
                        msgs.append(q.get(timeout=0.002))
                    except queue.Empty:
                        continue
            while True:
                try:
                    msgs.append(q.get_nowait())
                except queue.Empty:
                    break
            noted: dict[tuple[str, str], None] = {}
            for msg in msgs:
                if msg is None:
                    self._live_waiting[me] = 0
                    self._stop_worker(q)
                    return
                key = (msg.device_id, msg.stream)
                try:
                    w = self._workers.get(key)
                    if w is None:
                        w = self._workers[key] = StreamWorker(self, msg.device_id, msg.stream)
                    w.note(msg)
                    noted[key] = None
                    if key not in backlog:
                        live.setdefault(key, None)
                except Exception:  # noqa: BLE001 - one stream's failure must not stop the others
                    self._failed(key)
            # Only a noted stream can have become a backlog (a stepped one is re-placed below):
            # checking just those keeps a round over n live streams O(n), not O(n²).
            for key in [k for k in noted if k in live and k in self._workers and self._workers[k].catching_up()]:
                del live[key]
                backlog[key] = None
            self._live_waiting[me] = len(live)
            if live:
                key = self._next_live(live)
                lane, max_bytes = live, MAX_FEED_BYTES
            elif backlog:
                if msgs and self._live_elsewhere(me):
                    continue  # note the new messages' lanes first
                key = next(iter(backlog))
                lane, max_bytes = backlog, BACKLOG_PIECE_BYTES
                deferred_since = None
            else:
                continue
            del lane[key]
            w = self._workers.get(key)
            if w is None:
                continue
            try:
                if w.step(max_bytes):
                    (backlog if w.catching_up() else live)[key] = None
            except Exception:  # noqa: BLE001 - one stream's failure must not stop the others
                self._failed(key)
            self._live_waiting[me] = len(live)

    def _next_live(self, live: dict[tuple[str, str], None]) -> tuple[str, str]:
        """The live stream whose turn it is: the first one someone watches, else the first."""
        hub = getattr(self.events, "hub", None)
        watched = hub.watched() if hub is not None and len(live) > 1 else None
        if watched:
            for key in live:
                w = self._workers.get(key)
                if w is not None and w.patient_id in watched:
                    return key
        return next(iter(live))

    def _watched(self, pid: str) -> bool:
        wants = getattr(getattr(self.events, "hub", None), "wants_live", None)
        return bool(wants is not None and wants(pid))

    def _live_elsewhere(self, me: int) -> bool:
        """Live work waiting on another worker thread (streams ready, or messages not taken)."""
        return any(n for i, n in enumerate(self._live_waiting) if i != me) or any(
            q.qsize() for i, q in enumerate(self._queues) if i != me
        )

    def checkpoint_idle(self, q: queue.Queue) -> None:
        """Checkpoint this shard's streams whose analysis went past their checkpoint at least
        `checkpoint_every_s` after it (checkpoints are otherwise written only as chunks are fed):
        a stream that went quiet — or a backlog analysed in one burst — keeps its latest state,
        so a restart or another worker resumes from there."""
        now = time.monotonic()
        for w in list(self._workers.values()):
            if (
                w.seq > w.checkpointed_seq
                and now - w.checkpointed_at >= self.config.checkpoint_every_s
                and self._shard_of(w) is q
                and self.owns(w)
            ):
                try:
                    w.checkpoint_now()
                except Exception:  # noqa: BLE001 - retried at the next sweep
                    log.exception("checkpoint of %s/%s failed", w.device_id, w.stream)

    def owns(self, w: StreamWorker) -> bool:
        """Whether this process still analyses `w`'s patient (a scale-out worker may have
        handed it to another; one process always does)."""
        return True

    def _failed(self, key: tuple[str, str]) -> None:
        self.errors += 1
        self._workers.pop(key, None)  # re-created from its checkpoint on the next chunk
        log.exception("analysis of %s/%s failed", *key)

    def _stop_worker(self, q: queue.Queue) -> None:
        for w in list(self._workers.values()):
            if self._shard_of(w) is q:
                try:
                    w.checkpoint_now()
                except Exception:  # noqa: BLE001 - shutting down: log, keep going
                    log.exception("checkpoint at stop failed")

    def _shard_of(self, w: StreamWorker) -> queue.Queue:
        key = f"{w.device_id}\n{w.stream}".encode()
        return self._queues[zlib.crc32(key) % len(self._queues)]

    # -- hooks used by StreamWorker ------------------------------------------------------------
    def alert_row(self, pid, did, rule, severity, message, event_time, time_s, data, now) -> dict:
        return {
            "patient_id": pid,
            "device_id": did,
            "rule": rule,
            "severity": severity,
            "message": message,
            "event_time": event_time,
            "time_s": time_s,
            "raised_at": now,
            "late": (now - event_time) > self.config.late_after_s,
            "state": "new",
            "data": canonical_json(data),
        }

    def health_alerts(self, w: StreamWorker, now: float) -> list[dict]:
        """Not worn: non-wear epochs for `not_worn_s` (dated at its start: raised once per run)."""
        if w.nonwear_since is not None and now - w.nonwear_since >= self.config.not_worn_s:
            return [
                self.alert_row(
                    w.patient_id, w.device_id, "not_worn", "warning", "sensor not worn", w.nonwear_since, None, {}, now
                )
            ]
        return []

    def after_chunk(self, w: StreamWorker, seqs: list[int], out, new_alerts: list[dict], epochs: list[dict]) -> None:
        done = time.monotonic()
        for q in seqs:
            t = w.arrived.pop(q, None)
            if t:
                self.latency_s.append((done - t, w.patient_id))
                w.arrived_at = time.time() - (done - t)
        self.chunks_analysed += len(seqs)
        st = self.status.setdefault(w.patient_id, {"patient_id": w.patient_id})
        st.update(device_id=w.device_id, stream=w.stream, analysed_seq=w.seq, ack_seq=w.ack_seq, qc=out.qc)
        smp = out.samples
        if smp is not None and len(smp):
            st.update(
                device_time_s=float(smp.time_s[-1]),
                sample_utc=w.utc(float(smp.time_s[-1])),
                quat=[float(x) for x in smp.quat[-1]],
                down=[float(x) for x in smp.down_sensor[-1]],
            )
            if self._watched(w.patient_id):
                st.update(now_values(smp.time_s, smp.acc_m_s2, w.session.settings.upright_axis))
        for e in epochs:
            d = e["data"]
            if e["kind"] == "posture_epoch":
                import json

                code = json.loads(d).get("posture")
                st["posture"] = POSTURES[code] if isinstance(code, int) and 0 <= code < len(POSTURES) else None
            elif e["kind"] == "enmo_epoch":
                import json

                dd = json.loads(d)
                st["enmo_mg"], st["nonwear"] = dd.get("enmo_mg"), dd.get("nonwear")
        self.events.analysed(w, out, new_alerts, st)
