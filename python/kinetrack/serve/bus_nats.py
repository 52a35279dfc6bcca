"""The service's bus on NATS JetStream: the durable log between the scale-out roles.

* `publish` (ingest role) stores a chunk — its bytes and (device, stream, seq, ack_seq) in
  headers — on the stream `KT_CHUNKS`, subject `kt.chunk.<patient hex>`, and returns only when
  JetStream has acknowledged storing it (so ingest acknowledges the gateway after that). The
  message id `device/stream/seq` lets JetStream drop a re-publish within its duplicate window.
* `consume` (worker role) runs the ownership loop: every worker heartbeats in the KV bucket
  `kt_workers` and holds a lease per patient in `kt_leases` (bucket TTL = `lease_ttl_s`; an owner
  renews with compare-and-set on the revision, so exactly one worker holds a patient, and a
  lease nobody renews disappears). A worker takes up to ceil(patients / live workers) patients
  and gives up any surplus, so patients spread over the workers and a dead worker's patients
  are taken within about `lease_ttl_s` + one tick. A worker whose process died (kill -9, crash)
  is noticed sooner: each worker answers on its own core-NATS subject `kt.worker.<id hex>`, and
  the others probe their peers every `PROBE_S`; the server answers "no responders" at once when
  a peer's connection is gone (a live but CPU-starved peer merely answers late, which counts as
  alive), and the prober then deletes the dead peer's heartbeat and leases and takes its patients
  without waiting for the TTL. For each patient it owns, an ordered
  consumer replays the patient's subject from the start; the analysis resumes from its
  checkpoint in the shared database and skips what the checkpoint covers, and its outputs are
  upserts and alerts inserted by their idempotency key (patient, rule, event time), so a chunk
  analysed twice during a hand-over changes nothing.

The NATS client is asyncio; `NatsBus` runs it on a thread of its own so the service's
synchronous code calls `publish` / `consume` as on `InProcessBus`."""

from __future__ import annotations

import asyncio
import concurrent.futures
import hashlib
import logging
import math
import threading
import time
import uuid
from collections.abc import Callable

from ..errors import KinetrackError
from .bus import ChunkReady

log = logging.getLogger("kinetrack.serve.bus_nats")

STREAM = "KT_CHUNKS"
SUBJECT_PREFIX = "kt.chunk"
LEASES, PATIENTS, WORKERS = "kt_leases", "kt_patients", "kt_workers"
DUPLICATE_WINDOW_S = 120.0
# A lease nobody renews for this long is free. Long enough that a worker starved of CPU for a few
# seconds (a loaded machine) keeps its patients; short enough that a dead worker's patients
# resume within the 10-s goal (TTL + one tick of TTL/3 + replay from the checkpoint).
LEASE_TTL_S = 6.0
REPLAY_MIN_S, REPLAY_MAX_S = 1.0, 60.0  # back-off between replays of one patient's subject
# A taken patient's consumer starts this long before its start hint (clock skew between the
# ingest host, whose clock dates the chunk index, and the NATS server, whose clock dates messages).
START_MARGIN_S = 60.0
# How often a worker probes its peers' liveness subjects (a dead peer's patients move this soon),
# and how long a probe may wait for a slow (starved) peer before it counts as alive anyway.
PROBE_S, PROBE_TIMEOUT_S = 0.5, 2.0
TICK_MAX_S = 1.5  # renewal and balancing period: TTL / 4, at most this (a new worker gets its share soon)
LIVENESS_PREFIX = "kt.worker"


class BusUnavailable(KinetrackError):
    """NATS did not store a chunk (down, unreachable, or too slow): nothing is acknowledged."""


def patient_token(pid: str) -> str:
    """A subject / KV key token for any patient id (ids may hold '.', '*', '>' or spaces)."""
    return pid.encode().hex()


def liveness_subject(worker_id: str) -> str:
    """The core-NATS subject a consuming worker answers liveness probes on."""
    return f"{LIVENESS_PREFIX}.{worker_id.encode().hex()}"


class NatsBus:
    """`Bus` on JetStream; `worker_id` names this process in the ownership buckets."""

    def __init__(
        self,
        url: str,
        *,
        lease_ttl_s: float = LEASE_TTL_S,
        publish_timeout_s: float = 5.0,
        worker_id: str | None = None,
        read_chunk: Callable[[str, str, int], bytes] | None = None,
        start_margin_s: float = START_MARGIN_S,
    ) -> None:
        self.url = url
        self.lease_ttl_s = float(lease_ttl_s)
        self.publish_timeout_s = float(publish_timeout_s)
        self.worker_id = worker_id or f"w-{uuid.uuid4().hex[:8]}"
        self.read_chunk = read_chunk
        self.start_margin_s = float(start_margin_s)
        self.owned: dict[str, int] = {}  # patient token → lease revision
        self.patient_ids: dict[str, str] = {}  # token → patient id
        self.published = 0
        self.delivered = 0
        self.takeovers = 0
        self.ignored = 0  # delivered after this worker gave the patient up (its new owner replays them)
        self.replays = 0
        self.reaped = 0  # dead peers whose leases this worker removed (found by the liveness probe)
        self._peers: set[str] = set()  # other workers' ids from the last heartbeat listing
        self._owning = asyncio.Lock()  # one ownership change at a time (tick, renewal, reaping)
        self._replay_due: dict[str, tuple[float, float]] = {}  # token → (last replay, back-off s)
        self.on_owned_change: Callable[[set[str]], None] | None = None
        # patient id → UTC seconds when the first chunk its analysis still needs was received
        # (None: replay from the start); called on a worker thread when a patient is taken.
        self.start_hint: Callable[[str], float | None] | None = None
        self._subs: dict[str, object] = {}
        self._known: set[str] = set()
        self._callback: Callable[[ChunkReady], None] | None = None
        self._closing = False
        self._task: asyncio.Task | None = None
        self._probe_task: asyncio.Task | None = None
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="nats-bus", daemon=True)
        self._thread.start()
        try:
            self._call(self._connect(), 15.0)
        except BaseException:
            self._stop_loop()
            raise

    # -- plumbing ------------------------------------------------------------------------------
    def _call(self, coro, timeout_s: float):
        fut = asyncio.run_coroutine_threadsafe(coro, self._loop)
        try:
            return fut.result(timeout_s)
        except concurrent.futures.TimeoutError:
            fut.cancel()
            raise BusUnavailable(f"NATS at {self.url} did not answer within {timeout_s:.0f} s") from None

    async def _connect(self) -> None:
        import nats
        from nats.js.api import StorageType, StreamConfig

        try:
            self.nc = await nats.connect(
                self.url, connect_timeout=5, max_reconnect_attempts=-1, reconnect_time_wait=0.5, name=self.worker_id
            )
        except Exception as exc:  # noqa: BLE001 - any connect failure is "unavailable"
            raise BusUnavailable(f"cannot connect to NATS at {self.url}: {exc}") from None
        self.js = self.nc.jetstream()
        cfg = StreamConfig(
            name=STREAM,
            subjects=[f"{SUBJECT_PREFIX}.>"],
            storage=StorageType.FILE,
            duplicate_window=DUPLICATE_WINDOW_S,
        )
        try:
            await self.js.add_stream(cfg)
        except Exception:  # noqa: BLE001 - exists with another config: keep the operator's
            await self.js.stream_info(STREAM)
        self.leases = await self._bucket(LEASES, ttl=self.lease_ttl_s)
        self.patients = await self._bucket(PATIENTS)
        self.workers = await self._bucket(WORKERS, ttl=self.lease_ttl_s)

    async def _bucket(self, name: str, ttl: float | None = None):
        """Bind to a KV bucket, creating it when absent (the first process sets its TTL)."""
        from nats.js.errors import BucketNotFoundError

        try:
            kv = await self.js.key_value(name)
        except BucketNotFoundError:
            try:
                return await self.js.create_key_value(bucket=name, ttl=ttl, history=1)
            except Exception:  # noqa: BLE001 - another process created it just now
                kv = await self.js.key_value(name)
        if name in (LEASES, WORKERS):
            info = await self.js.stream_info(f"KV_{name}")
            self.lease_ttl_s = float(info.config.max_age or self.lease_ttl_s)  # the bucket's TTL rules
        return kv

    def _stop_loop(self) -> None:
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(5)

    def close(self) -> None:
        """Give up leases (so others take over at once) and disconnect."""
        self._closing = True
        try:
            self._call(self._close(), 10.0)
        except Exception:  # noqa: BLE001 - closing: the lease expires by itself anyway
            log.warning("NATS bus close was not clean", exc_info=True)
        self._stop_loop()

    async def _close(self) -> None:
        for task in (self._task, self._probe_task):
            if task is not None:
                task.cancel()
        for tok in list(self.owned):
            await self._release(tok)
        await self.nc.drain()
        if not self.nc.is_closed:
            await self.nc.close()
        # The client's reader/flusher tasks end with the connection; collect them before the loop stops.
        rest = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
        for t in rest:
            t.cancel()
        await asyncio.gather(*rest, return_exceptions=True)

    # -- ingest side ---------------------------------------------------------------------------
    def publish(self, msg: ChunkReady) -> None:
        """Store the chunk on JetStream; returns once stored (else raises `BusUnavailable`)."""
        data = msg.data
        if data is None:
            if self.read_chunk is None:
                raise BusUnavailable(f"chunk {msg.device_id}/{msg.stream}/{msg.seq} has no bytes to publish")
            data = self.read_chunk(msg.device_id, msg.stream, msg.seq)
        self._call(self._publish(msg, data), self.publish_timeout_s + 1.0)
        self.published += 1

    def publish_batch(self, msgs: list[ChunkReady]) -> None:
        """Store several chunks at once (publishes in flight together, one wait for all the
        acknowledgements); returns once JetStream stored every one, else raises `BusUnavailable`."""
        if not msgs:
            return
        items = []
        for msg in msgs:
            data = msg.data
            if data is None:
                if self.read_chunk is None:
                    raise BusUnavailable(f"chunk {msg.device_id}/{msg.stream}/{msg.seq} has no bytes to publish")
                data = self.read_chunk(msg.device_id, msg.stream, msg.seq)
            items.append((msg, data))

        async def _all() -> None:
            await asyncio.gather(*(self._publish(m, d) for m, d in items))

        self._call(_all(), self.publish_timeout_s + 1.0)
        self.published += len(items)

    async def _publish(self, msg: ChunkReady, data: bytes) -> None:
        tok = patient_token(msg.patient_id)
        headers = {
            "Nats-Msg-Id": f"{msg.device_id}/{msg.stream}/{msg.seq}",
            "kt-device": msg.device_id,
            "kt-stream": msg.stream,
            "kt-patient": msg.patient_id,
            "kt-seq": str(msg.seq),
            "kt-ack": str(msg.ack_seq),
            "kt-sent": repr(time.time()),
        }
        try:
            if tok not in self._known:
                await self.patients.put(tok, msg.patient_id.encode())
                self._known.add(tok)
            await self.js.publish(
                f"{SUBJECT_PREFIX}.{tok}", data, timeout=self.publish_timeout_s, stream=STREAM, headers=headers
            )
        except Exception as exc:  # noqa: BLE001 - timeout, no responders, disconnected
            raise BusUnavailable(f"JetStream did not store chunk {headers['Nats-Msg-Id']}: {exc!r}") from None

    def notify(self, subject: str, payload: bytes) -> None:
        """Fire-and-forget core NATS message (e.g. a new alert for the api role's clients)."""
        self._loop.call_soon_threadsafe(lambda: self._loop.create_task(self.nc.publish(subject, payload)))

    def subscribe_events(self, subject: str, callback: Callable[[bytes], None]) -> None:
        """Core NATS subscription; `callback(payload)` runs on the bus thread."""

        async def _sub() -> None:
            async def handler(m) -> None:
                callback(bytes(m.data))

            await self.nc.subscribe(subject, cb=handler)

        self._call(_sub(), 10.0)

    # -- worker side ---------------------------------------------------------------------------
    def consume(self, callback: Callable[[ChunkReady], None]) -> None:
        """Start owning patients; `callback` gets every chunk of an owned patient, in order."""
        self._callback = callback
        self._call(self._start(), 10.0)

    async def _start(self) -> None:
        async def alive(m) -> None:
            await m.respond(b"alive")

        # Answer liveness probes before holding any lease, so a peer never finds us leasing but mute.
        await self.nc.subscribe(liveness_subject(self.worker_id), cb=alive)
        self._task = self._loop.create_task(self._ownership_loop())
        self._probe_task = self._loop.create_task(self._probe_loop())

    @property
    def tick_s(self) -> float:
        """Renewal and balancing period: a quarter of the TTL (at most TICK_MAX_S), so a starved
        worker may miss two renewals and still keep its leases."""
        return min(self.lease_ttl_s / 4.0, TICK_MAX_S)

    async def _ownership_loop(self) -> None:
        await self.workers.put(self.worker_id, b"alive")
        await asyncio.sleep(self.tick_s)  # let the other workers' heartbeats show first
        while not self._closing:
            try:
                async with self._owning:
                    await self._tick()
            except asyncio.CancelledError:
                raise
            except Exception:  # noqa: BLE001 - a NATS hiccup: try again next tick
                log.warning("ownership tick failed", exc_info=True)
            await asyncio.sleep(self.tick_s)

    async def _probe_loop(self) -> None:
        """Every PROBE_S, ask each peer whether it lives; a peer whose connection is gone (the
        server says "no responders") is reaped at once and its patients taken in a tick."""
        from nats.errors import NoRespondersError

        async def dead(peer: str) -> bool:
            try:
                await self.nc.request(liveness_subject(peer), b"", timeout=PROBE_TIMEOUT_S)
            except NoRespondersError:
                return True
            except Exception:  # noqa: BLE001 - timeout (a starved peer) or our own hiccup: alive
                return False
            return False

        while not self._closing:
            await asyncio.sleep(PROBE_S)
            peers = sorted(self._peers)
            try:
                gone = [p for p, d in zip(peers, await asyncio.gather(*(dead(p) for p in peers))) if d]
                if gone:
                    async with self._owning:
                        await self._reap(set(gone))
                        await self._tick()
            except asyncio.CancelledError:
                raise
            except Exception:  # noqa: BLE001 - try again at the next probe; the TTL still frees leases
                log.warning("liveness probe failed", exc_info=True)

    async def _reap(self, gone: set[str]) -> None:
        """Delete the heartbeat and every lease of the dead workers `gone` (compare-and-delete on
        the lease's revision, so a lease renewed or re-taken meanwhile is left alone)."""
        for peer in gone:
            log.info("worker gone", extra={"event": "peer_gone", "worker": self.worker_id, "peer": peer})
            try:
                await self.workers.delete(peer)
            except Exception:  # noqa: BLE001 - expired meanwhile
                pass
            self._peers.discard(peer)
        for tok in await self._keys(self.leases):
            try:
                e = await self.leases.get(tok)
            except Exception:  # noqa: BLE001 - expired or deleted between keys() and get()
                continue
            if e.value is not None and e.value.decode() in gone:
                try:
                    await self.leases.delete(tok, last=e.revision)
                    self.reaped += 1
                except Exception:  # noqa: BLE001 - changed meanwhile: its holder lives
                    pass

    async def _keys(self, kv) -> list[str]:
        from nats.js.errors import NoKeysError

        try:
            return list(await kv.keys())
        except NoKeysError:
            return []

    async def _tick(self) -> None:
        from nats.js.errors import KeyWrongLastSequenceError

        await self.workers.put(self.worker_id, b"alive")

        async def renew(tok: str, rev: int) -> None:
            try:
                self.owned[tok] = await self.leases.update(tok, self.worker_id.encode(), last=rev)
            except Exception:  # noqa: BLE001 - lost it (expired and taken): stop at once
                log.warning("lease of patient %s lost", tok)
                await self._drop(tok)

        await asyncio.gather(*(renew(t, r) for t, r in list(self.owned.items())))
        workers = await self._keys(self.workers)
        self._peers = set(workers) - {self.worker_id}
        patients = await self._keys(self.patients)
        target = math.ceil(len(patients) / max(1, len(workers)))
        changed = False
        while len(self.owned) > target:
            await self._release(max(self.owned))
            changed = True
        want: list[str] = []
        if len(self.owned) < target:  # listing the leases costs a consumer on the server: only when taking more
            # Each worker tries the patients in its own order, so workers starting together collide little.
            order = sorted(patients, key=lambda t: hashlib.sha1(f"{self.worker_id}/{t}".encode()).digest())
            held = set(await self._keys(self.leases))  # leases live now (any worker's)
            want = [t for t in order if t not in self.owned and t not in held][: target - len(self.owned)]

        async def lease(tok: str) -> str | None:
            try:
                self.owned[tok] = await self.leases.create(tok, self.worker_id.encode())
            except KeyWrongLastSequenceError:
                return None  # someone holds it
            except Exception:  # noqa: BLE001 - timeout etc.: not ours; an orphan lease expires
                log.warning("lease of patient %s not taken", tok, exc_info=True)
                return None
            return tok

        # Leases and consumers in parallel: a worker taking over many patients must not
        # create their consumers one round trip after another.
        got = [t for t in await asyncio.gather(*(lease(t) for t in want)) if t is not None]
        subscribed = await asyncio.gather(*(self._subscribe(t) for t in got), return_exceptions=True)
        for tok, res in zip(got, subscribed):
            if isinstance(res, BaseException):  # a lease we cannot consume goes back at once
                log.warning("consumer for patient %s failed: %r", tok, res)
                await self._release(tok)
        got = [t for t in got if t in self.owned]
        self.takeovers += len(got)
        changed = changed or bool(got)
        if changed and self.on_owned_change is not None:
            self.on_owned_change({self.patient_ids.get(t, t) for t in self.owned})

    async def _subscribe(self, tok: str, from_start: bool = False) -> None:
        from datetime import datetime, timezone

        from nats.js.api import ConsumerConfig, DeliverPolicy

        if tok not in self.patient_ids:
            try:
                self.patient_ids[tok] = (await self.patients.get(tok)).value.decode()
            except Exception:  # noqa: BLE001 - the registry entry is informative only
                self.patient_ids[tok] = tok
        config = ConsumerConfig(deliver_policy=DeliverPolicy.ALL)
        if not from_start and self.start_hint is not None:
            # Not the patient's whole history: from a little before the first chunk its
            # analysis still needs (a missing chunk makes it ask for a replay from the start).
            try:
                t = await asyncio.to_thread(self.start_hint, self.patient_ids[tok])
            except Exception:  # noqa: BLE001 - no hint: from the start
                log.warning("start hint for patient %s failed", tok, exc_info=True)
                t = None
            log.info("consuming patient", extra={"event": "consume", "patient": self.patient_ids[tok], "from_utc": t})
            if t is not None:
                config = ConsumerConfig(
                    deliver_policy=DeliverPolicy.BY_START_TIME,
                    opt_start_time=datetime.fromtimestamp(t - self.start_margin_s, tz=timezone.utc),
                )

        async def handler(m) -> None:
            if tok not in self.owned or self._callback is None:
                self.ignored += 1
                return
            h = m.headers or {}
            try:
                msg = ChunkReady(
                    device_id=h["kt-device"],
                    stream=h["kt-stream"],
                    patient_id=h["kt-patient"],
                    seq=int(h["kt-seq"]),
                    ack_seq=int(h["kt-ack"]),
                    data=bytes(m.data),
                    # When ingest stored it, on this host's monotonic clock (wall clocks synced).
                    arrived_monotonic=time.monotonic() - max(0.0, time.time() - float(h.get("kt-sent", time.time()))),
                )
            except (KeyError, ValueError):
                log.error("chunk message without kinetrack headers on %s: skipped", m.subject)
                return
            self.delivered += 1
            self._callback(msg)

        self._subs[tok] = await self.js.subscribe(
            f"{SUBJECT_PREFIX}.{tok}", cb=handler, ordered_consumer=True, stream=STREAM, config=config
        )

    def owns(self, patient_id: str) -> bool:
        """Whether this worker holds `patient_id`'s lease now."""
        return patient_token(patient_id) in self.owned

    def replay(self, patient_id: str) -> bool:
        """Deliver an owned patient's chunks again from the start of its subject: the analysis
        lost or lacks some it was delivered (it failed and restarted from its checkpoint, or a
        chunk is missing) and skips again what its state already covers. Requests within the
        back-off (REPLAY_MIN_S, doubling to REPLAY_MAX_S while they keep coming) are merged.
        Thread-safe; True when a replay was started."""
        tok = patient_token(patient_id)
        now = time.monotonic()
        last, wait_s = self._replay_due.get(tok, (-math.inf, REPLAY_MIN_S))
        if now - last < wait_s:
            return False
        wait_s = min(REPLAY_MAX_S, wait_s * 2.0) if now - last < 4.0 * wait_s else REPLAY_MIN_S
        self._replay_due[tok] = (now, wait_s)
        self.replays += 1
        log.info("replaying patient %s", patient_id, extra={"event": "replay", "patient": patient_id})
        self._loop.call_soon_threadsafe(lambda: self._loop.create_task(self._resubscribe(tok)))
        return True

    async def _resubscribe(self, tok: str) -> None:
        if tok not in self.owned:
            return  # given up meanwhile: the new owner replays it anyway
        await self._unsubscribe(tok)
        try:
            await self._subscribe(tok, from_start=True)
        except Exception as exc:  # noqa: BLE001 - not consumable now: give the lease back
            log.warning("consumer for patient %s failed on replay: %r", tok, exc)
            await self._release(tok)

    async def _unsubscribe(self, tok: str) -> None:
        sub = self._subs.pop(tok, None)
        if sub is not None:
            try:
                await sub.unsubscribe()
            except Exception:  # noqa: BLE001 - already gone
                pass

    async def _drop(self, tok: str) -> None:
        self.owned.pop(tok, None)
        await self._unsubscribe(tok)

    async def _release(self, tok: str) -> None:
        rev = self.owned.get(tok)
        await self._drop(tok)
        if rev is not None:
            try:
                await self.leases.delete(tok, last=rev)
            except Exception:  # noqa: BLE001 - expired meanwhile: nothing to give back
                pass

    def owners(self) -> dict[str, str]:
        """patient id → worker id of every live lease (for metrics and tests)."""

        async def _owners() -> dict[str, str]:
            out = {}
            for tok in await self._keys(self.leases):
                try:
                    e = await self.leases.get(tok)
                except Exception:  # noqa: BLE001 - expired between keys() and get()
                    continue
                pid = self.patient_ids.get(tok) or bytes.fromhex(tok).decode(errors="replace")
                out[pid] = e.value.decode()
            return out

        return self._call(_owners(), 10.0)
