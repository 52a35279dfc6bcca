"""Scale-out roles of `kinetrack serve`: several processes, on one or many machines, sharing one
PostgreSQL database and one NATS JetStream (docs/deploy.md).

* `ingest` — the HTTP ingest of the one-node service with `NatsBus` as its bus: a chunk is
  acknowledged once it is on disk, in the database and stored by JetStream.
* `worker` — no HTTP API: owns patients through leases (`bus_nats`), runs their live analysis
  (`serve.analysis`) from their checkpoints, stores outputs and alerts (exactly once by the
  idempotency key) and queues webhooks; new alerts are also published on `kt.event.alert` for
  the api role's WebSocket clients. Serves `/healthz`, `/readyz` and `/metrics` on its own port.
* `api` — the REST/WebSocket API over the shared database, forwarding `kt.event.alert` to
  connected clinicians.

`python -m kinetrack.serve.roles worker --database URL --nats URL --data-dir DIR` runs a worker
(what `kinetrack serve --role worker` calls)."""

from __future__ import annotations

import argparse
import json
import logging
import math
import signal
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from .analysis import AnalysisPool
from .bus import ChunkNotDelivered, ChunkReady
from .bus_nats import LEASE_TTL_S, START_MARGIN_S, NatsBus
from .config import ServeConfig
from .metrics import Metrics
from .rawlog import RawLog

log = logging.getLogger("kinetrack.serve.roles")
ALERT_SUBJECT = "kt.event.alert"
START_HINT_CHUNKS = 64  # chunks after a stream's state whose arrival times bound a takeover's replay


class JsonLogFormatter(logging.Formatter):
    """One JSON object per line: time, level, logger, message and any `extra` fields."""

    _SKIP = set(vars(logging.makeLogRecord({}))) | {"message", "asctime"}

    def format(self, record: logging.LogRecord) -> str:
        doc = {
            "t": round(record.created, 3),
            "level": record.levelname,
            "logger": record.name,
            "msg": record.getMessage(),
        }
        doc.update({k: v for k, v in vars(record).items() if k not in self._SKIP})
        if record.exc_info:
            doc["exc"] = self.formatException(record.exc_info)
        return json.dumps(doc, default=str)


def structured_logging(level: int = logging.INFO) -> None:
    h = logging.StreamHandler(sys.stderr)
    h.setFormatter(JsonLogFormatter())
    root = logging.getLogger()
    root.handlers[:] = [h]
    root.setLevel(level)


def open_shared_storage(url: str):
    """The service's storage at `url` (PgStorage for postgresql URLs)."""
    from .storage import open_storage

    return open_storage(url)


def latency_of(entry) -> float:
    """Seconds of one `AnalysisPool.latency_s` entry: a number, or (seconds, patient id)."""
    return float(entry[0]) if isinstance(entry, tuple) else float(entry)


class WorkerPool(AnalysisPool):
    """The one-node analysis pool, fed by the bus: the stream is replayed from JetStream, so
    there is no local catch-up from a raw log, and a chunk's bytes always come with it. What
    the bus delivered is never lost: when a stream's analysis fails (it restarts from its
    checkpoint, dropping the chunks it held) or lacks a chunk, the bus replays the patient."""

    bus: NatsBus | None = None

    def __init__(self, *args, **kw) -> None:
        super().__init__(*args, **kw)
        self._patient_of: dict[tuple[str, str], str] = {}

    def resume_all(self) -> None:  # the owned patients' subjects are replayed instead
        return None

    def submit(self, msg: ChunkReady) -> None:
        self._patient_of[(msg.device_id, msg.stream)] = msg.patient_id
        super().submit(msg)

    def read_chunk(self, device_id: str, stream: str, seq: int) -> bytes:
        self._replay((device_id, stream))
        raise ChunkNotDelivered(f"chunk {device_id}/{stream}/{seq} not delivered yet (replay requested)")

    def start_hint(self, patient_id: str) -> float | None:
        """When (UTC s) ingest received the first chunk this worker's analysis of the patient
        still needs — after its in-memory state, else after its checkpoint — so a takeover
        replays the patient's subject from there, not from its first chunk; None (from the
        start) when a stream has no state yet or its next chunks are not indexed."""
        t = math.inf
        for srow in self.storage.list_streams(pid=patient_id):
            key = (srow["device_id"], srow["stream"])
            w = self._workers.get(key)
            if w is not None:
                seq = w.seq
            else:
                ck = self.storage.load_checkpoint(*key)
                seq = -1 if ck is None else int(ck["seq"])
            if seq < 0:
                return None
            rows = self.storage.chunks_between(key[0], key[1], seq, seq + START_HINT_CHUNKS)
            if not rows:
                return None
            t = min(t, min(float(r["received_at"]) for r in rows))
        return None if t == math.inf else t

    def owns(self, w) -> bool:
        return self.bus is None or self.bus.owns(w.patient_id)

    def _failed(self, key: tuple[str, str]) -> None:
        super()._failed(key)
        self._replay(key)

    def _replay(self, key: tuple[str, str]) -> None:
        pid = self._patient_of.get(key)
        if pid is not None and self.bus is not None:
            self.bus.replay(pid)

    first_done_at: float | None = None  # wall clock of the first / latest analysed chunk
    last_done_at: float | None = None

    latency_hist = None  # a prometheus Histogram observing each chunk's latency (seconds)

    def after_chunk(self, w, seqs, out, new_alerts, epochs) -> None:
        timed = sum(1 for q in seqs if w.arrived.get(q))  # chunks whose latency the pool records now
        super().after_chunk(w, seqs, out, new_alerts, epochs)
        if self.latency_hist is not None:
            for i in range(1, min(timed, len(self.latency_s)) + 1):
                self.latency_hist.observe(latency_of(self.latency_s[-i]))
        now = time.time()
        if self.first_done_at is None:
            self.first_done_at = now
        self.last_done_at = now


class WorkerEvents:
    """After each analysed chunk: alerts announced once (webhooks queued, the api role told
    through NATS), metrics and structured logs."""

    def __init__(self, config: ServeConfig, storage, bus: NatsBus, metrics: Metrics) -> None:
        from .alerts import AlertService
        from .hub import Hub

        self.alerts = AlertService(config, storage, Hub())
        self.bus, self.metrics = bus, metrics

    def analysed(self, worker, out, new_alerts: list[dict], status: dict) -> None:
        from . import views

        self.alerts.analysed(worker, out, new_alerts, status)
        for a in new_alerts:
            self.metrics.alerts.labels(a["rule"]).inc()
            log.info(
                "alert raised",
                extra={"event": "alert", "patient": a["patient_id"], "rule": a["rule"], "event_time": a["event_time"]},
            )
            self.bus.notify(
                ALERT_SUBJECT,
                json.dumps({"type": "alert", "event": "new", "alert": views.alert(a)}, default=str).encode(),
            )


def _http(metrics: Metrics, ready: threading.Event, addr: str, stats=None) -> ThreadingHTTPServer:
    host, _, port = addr.rpartition(":")

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args) -> None:
            pass

        def do_GET(self) -> None:
            if self.path == "/healthz":
                body, ctype, code = b'{"status":"ok"}', "application/json", 200
            elif self.path == "/readyz":
                ok = ready.is_set()
                body = json.dumps({"ready": ok}).encode()
                ctype, code = "application/json", 200 if ok else 503
            elif self.path == "/metrics":
                body, ctype = metrics.exposition()
                code = 200
            elif self.path.startswith("/stats") and stats is not None:
                from urllib.parse import parse_qs, urlsplit

                q = parse_qs(urlsplit(self.path).query)
                body = json.dumps(stats(reset=q.get("reset") == ["1"], counts=q.get("counts") == ["1"])).encode()
                ctype, code = "application/json", 200
            else:
                body, ctype, code = b'{"status":404}', "application/json", 404
            self.send_response(code)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

    srv = ThreadingHTTPServer((host or "127.0.0.1", int(port or 0)), Handler)
    threading.Thread(target=srv.serve_forever, daemon=True, name="worker-http").start()
    return srv


def run_worker(
    config: ServeConfig,
    nats_url: str,
    *,
    worker_id: str | None = None,
    lease_ttl_s: float = LEASE_TTL_S,
    start_margin_s: float = START_MARGIN_S,
    http_addr: str = "127.0.0.1:0",
    stop: threading.Event | None = None,
    on_ready=None,
) -> None:
    """Run one worker until `stop` (SIGTERM/SIGINT from `main`)."""
    stop = stop or threading.Event()
    ready = threading.Event()
    metrics = Metrics("worker")
    storage = open_shared_storage(config.db_url)
    rawlog = RawLog(Path(config.data_dir) / "worker-raw")  # unused by WorkerPool; its constructor wants one
    bus = NatsBus(nats_url, worker_id=worker_id, lease_ttl_s=lease_ttl_s, start_margin_s=start_margin_s)
    events = WorkerEvents(config, storage, bus, metrics)
    pool = WorkerPool(config, storage, rawlog, events)
    pool.bus = bus
    bus.start_hint = pool.start_hint
    pool.latency_hist = metrics.latency

    def stats(reset: bool = False, counts: bool = False) -> dict:
        """Latencies since the last reset and each patient's analysed seq (for benchmarks);
        `counts`: only the counters (cheap enough to poll while measuring CPU)."""
        import numpy as np

        if counts:
            return {
                "latency_n": len(pool.latency_s),
                "chunks_analysed": pool.chunks_analysed,
                "backlog": pool.backlog(),
                "errors": pool.errors,
                "first_done_at": pool.first_done_at,
                "last_done_at": pool.last_done_at,
            }
        lat = np.asarray([latency_of(v) for v in list(pool.latency_s)], dtype=np.float64) * 1e3
        if reset:
            pool.latency_s.clear()
        out = {f"latency_p{p}_ms": float(np.percentile(lat, p)) if lat.size else None for p in (50, 90, 99)}
        out.update(
            worker=bus.worker_id,
            latency_n=int(lat.size),
            chunks_analysed=pool.chunks_analysed,
            backlog=pool.backlog(),
            errors=pool.errors,
            replays=bus.replays,
            ignored=bus.ignored,
            delivered=bus.delivered,
            owned=sorted(bus.patient_ids.get(t, t) for t in bus.owned),
            analysed_seq={pid: st.get("analysed_seq") for pid, st in list(pool.status.items())},
            first_done_at=pool.first_done_at,
            last_done_at=pool.last_done_at,
        )
        return out

    srv = _http(metrics, ready, http_addr, stats)

    def owned(pids: set[str]) -> None:
        metrics.owned.labels(bus.worker_id).set(len(pids))
        log.info("patients owned", extra={"event": "owned", "worker": bus.worker_id, "patients": sorted(pids)})

    def submit(msg: ChunkReady) -> None:
        pool.submit(msg)

    bus.on_owned_change = owned
    pool.start()
    bus.consume(submit)
    ready.set()
    log.info("worker ready", extra={"event": "ready", "worker": bus.worker_id, "port": srv.server_address[1]})
    if on_ready is not None:
        on_ready(bus, srv.server_address[1])
    takeovers = 0
    try:
        while not stop.wait(0.5):
            metrics.backlog.set(pool.backlog())
            for pid, st in list(pool.status.items()):
                metrics.lag.labels(pid).set(max(0, int(st.get("ack_seq", -1)) - int(st.get("analysed_seq", -1))))
            if bus.takeovers > takeovers:
                metrics.takeovers.inc(bus.takeovers - takeovers)
                takeovers = bus.takeovers
    finally:
        ready.clear()
        bus.close()  # give the leases back first: another worker takes over at once
        pool.stop()
        srv.shutdown()
        storage.engine.dispose()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m kinetrack.serve.roles", description=__doc__)
    p.add_argument("role", choices=("worker",))
    p.add_argument("--database", required=True, help="postgresql://… shared by every role")
    p.add_argument("--nats", required=True, help="nats://host:port of the JetStream server")
    p.add_argument("--data-dir", type=Path, required=True)
    p.add_argument("--worker-id", default=None)
    p.add_argument("--lease-ttl-s", type=float, default=LEASE_TTL_S)
    p.add_argument(
        "--start-margin-s",
        type=float,
        default=START_MARGIN_S,
        help="a taken patient is replayed from this long before its first needed chunk (clock skew)",
    )
    p.add_argument(
        "--checkpoint-every-s",
        type=float,
        default=ServeConfig.checkpoint_every_s,
        help="session checkpoint interval (the one-node default; a takeover re-analyses at most this much)",
    )
    p.add_argument("--threads", type=int, default=2, help="analysis threads")
    p.add_argument("--http", default="127.0.0.1:0", help="health/metrics address (host:port)")
    args = p.parse_args(argv)
    structured_logging()
    config = ServeConfig(
        data_dir=args.data_dir,
        database_url=args.database,
        checkpoint_every_s=args.checkpoint_every_s,
        analysis_workers=args.threads,
    )
    stop = threading.Event()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())

    def announce(bus, port) -> None:
        print(json.dumps({"ready": True, "worker": bus.worker_id, "port": port}), flush=True)

    run_worker(
        config,
        args.nats,
        worker_id=args.worker_id,
        lease_ttl_s=args.lease_ttl_s,
        start_margin_s=args.start_margin_s,
        http_addr=args.http,
        stop=stop,
        on_ready=announce,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())


# -- ingest and api roles: the one-node HTTP service with NATS behind it ---------------------


class PublishOnlyBus:
    """The ingest side of `NatsBus`: chunks go to JetStream; analysis happens on the workers."""

    def __init__(self, bus: NatsBus) -> None:
        self.bus = bus

    def publish(self, msg: ChunkReady) -> None:
        self.bus.publish(msg)

    def publish_batch(self, msgs: list[ChunkReady]) -> None:
        self.bus.publish_batch(msgs)

    def consume(self, callback) -> None:
        return None


class NoAnalysis:
    """Stands in for the analysis pool in the HTTP roles (the workers analyse)."""

    def __init__(self) -> None:
        from collections import deque

        self.status: dict[str, dict] = {}
        self.latency_s = deque(maxlen=1)
        self.chunks_analysed = 0
        self.errors = 0

    def start(self) -> None:
        return None

    def stop(self) -> None:
        return None

    def submit(self, msg: ChunkReady) -> None:
        return None

    def backlog(self) -> int:
        return 0


def role_service(config: ServeConfig, role: str, nats_url: str):
    """The `Service` of an ingest or api process. ingest: chunk uploads (acknowledged after
    JetStream stored them) and the read API; api: the same plus the periodic checks
    (escalation, device health), webhook delivery and WebSocket pushes of the workers' alerts —
    run exactly one api process, or webhooks are sent once per api process."""
    from .service import Service

    if role not in ("ingest", "api"):
        raise ValueError(role)

    class RoleService(Service):
        def __init__(self) -> None:
            self.nats = NatsBus(nats_url, worker_id=f"{role}-{uuid4_hex()}")
            super().__init__(config, bus=PublishOnlyBus(self.nats))  # opens PgStorage for postgresql URLs
            self.role = role
            self.pool = NoAnalysis()

        async def start(self) -> None:
            import asyncio

            if self.role == "api":
                await super().start()

                def forward(payload: bytes) -> None:
                    doc = json.loads(payload)
                    self.hub.publish_alert(doc.get("event", "new"), doc["alert"])

                self.nats.subscribe_events(ALERT_SUBJECT, forward)
            else:
                self.hub.bind(asyncio.get_running_loop())
                self.ingest.start()

        async def stop(self) -> None:
            import asyncio

            await super().stop()
            await asyncio.to_thread(self.nats.close)

    return RoleService()


def uuid4_hex() -> str:
    import uuid

    return uuid.uuid4().hex[:8]


def role_app(config: ServeConfig, role: str, nats_url: str):
    """The FastAPI app of an ingest / api process, with /readyz and /metrics beside the API."""
    from fastapi import Response

    from .app import create_app
    from .storage_pg import is_postgres

    if config.database_url is None or not is_postgres(config.database_url):
        from ..errors import KinetrackError

        raise KinetrackError("the scale-out roles share one PostgreSQL database: give --database postgresql://…")
    svc = role_service(config, role, nats_url)
    app = create_app(config, service=svc)
    metrics = Metrics(role)
    seen = {"chunks": 0, "bytes": 0}

    @app.get("/readyz", include_in_schema=False)
    def readyz() -> Response:
        ok = not svc.nats.nc.is_closed and svc.nats.nc.is_connected
        return Response(json.dumps({"ready": ok}), status_code=200 if ok else 503, media_type="application/json")

    @app.get("/metrics", include_in_schema=False)
    def prometheus() -> Response:
        metrics.chunks.inc(max(0, svc.ingest.chunks_stored - seen["chunks"]))
        metrics.bytes.inc(max(0, svc.ingest.bytes_stored - seen["bytes"]))
        seen.update(chunks=svc.ingest.chunks_stored, bytes=svc.ingest.bytes_stored)
        body, ctype = metrics.exposition()
        return Response(body, media_type=ctype)

    return app


def run_worker_cli(args, config: ServeConfig) -> int:
    """`kinetrack serve --role worker`: health and metrics on --host:--port, until SIGTERM."""
    structured_logging(getattr(logging, str(getattr(args, "log_level", "info")).upper(), logging.INFO))
    if not args.nats:
        from ..errors import KinetrackError

        raise KinetrackError("--role worker needs --nats nats://host:port")
    stop = threading.Event()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())
    run_worker(config, args.nats, http_addr=f"{args.host}:{args.port}", stop=stop)
    return 0
