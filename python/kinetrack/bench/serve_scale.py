"""`kinetrack bench serve_scale --database postgresql://… --nats nats://…`: the scale-out figures
of the service on NATS JetStream + PostgreSQL, as JSON records (`metric`, `value`, `unit`, …).
Everything listens on 127.0.0.1; every phase is bounded (steps, seconds, timeouts).

Devices send the one-node benchmark's 100-Hz imu28 stream (bench/serve.py), one 1-s chunk per
second, through the service's `Ingest` (in this process, no HTTP) → JetStream → worker
processes (`python -m kinetrack.serve.roles worker`, one analysis thread each, pinned to a core
each when there are two). Before any measured window every device's first `LIVE_WARMUP_S`
chunks are sent as a backlog and analysed, so the window times live analysis, not the
session's 30-s start-up (which holds samples, then analyses them at once).

* Ramp (`--workers`, `--devices`, `--step-s`): for 1 and 2 workers, steps of devices; per step
  chunks offered / analysed, ingest acknowledgement latency (submit → on disk, in PostgreSQL
  and stored by JetStream) and worker latency (stored by JetStream → analysed, alerts stored),
  p50/p99. A step is *sustained* when ≥ 99 % of its chunks were analysed within 3 s of its end
  and the p99 ≤ `--p99-ms`; `devices` is the largest sustained step, `two_worker_ratio` 2 / 1.
* Live comparison (`--live-devices`, `--live-s`): the same fixed load through 1 worker, then
  2; chunks analysed, latency, and CPU ms per chunk of the workers and of this process (load
  generator + ingest) — which of the two is the bottleneck on this machine.
* Drain (`--drain-devices`, `--drain-s`): a backlog analysed by the one-node pool (in-process,
  the service's own alert path) and by 1 and 2 workers fed by JetStream: chunks per wall
  second and per CPU-second of the analysing processes (`worker_vs_one_node`,
  `two_vs_one_worker`).
* Takeover: with two workers under load, SIGKILL the one owning the most patients and time
  until every one of its patients is analysed again by the survivor.
* FHIR: export of `--fhir-patient-days` patient-days (a full daily row, `--fhir-bouts` walking
  bouts and one alert per day) — wall time and bytes.

Every process shares this machine's cores with the database, NATS and the load generator; the
records say so (`cores`)."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
import urllib.request
import uuid
from pathlib import Path

import numpy as np

from ..serve.analysis import LIVE_EMIT_EVERY_S
from ..serve.bus_nats import LEASE_TTL_S
from .serve import RATE_HZ  # the one-node benchmark's device rate (100 Hz)

log = logging.getLogger("kinetrack.bench.serve_scale")

PROFILE = "modern-imu"
CHUNK_S = 1.0
LIVE_WARMUP_S = 35  # chunks sent before a live measurement: past the session's 30-s start-up


def add_arguments(p) -> None:
    p.add_argument("--database", required=True, help="postgresql://… (a fresh database is created per run)")
    p.add_argument("--nats", required=True, help="nats://host:port with JetStream")
    p.add_argument("--workers", default="1,2", help="worker counts to measure (default 1,2)")
    p.add_argument("--devices", default="10,20,40,60,80", help="device ramp (default 10,20,40,60,80)")
    p.add_argument("--step-s", type=float, default=15.0, help="seconds of load per step")
    p.add_argument("--p99-ms", type=float, default=100.0, help="sustained: end-to-end p99 at most this")
    p.add_argument("--no-takeover", action="store_true", help="skip the kill -9 takeover measurement")
    p.add_argument("--drain-devices", type=int, default=60, help="backlog-drain capacity test: devices (0 = skip)")
    p.add_argument(
        "--drain-s",
        type=float,
        default=90.0,
        help="seconds of chunks per device in the backlog (> the session's 30-s start-up, or little is analysed)",
    )
    p.add_argument("--drain-timeout-s", type=float, default=300.0, help="give up a drain after this long")
    p.add_argument(
        "--live-devices", type=int, default=40, help="fixed live load for the 1-vs-2-worker comparison (0 = skip)"
    )
    p.add_argument("--live-s", type=float, default=30.0, help="seconds of the fixed live load")
    p.add_argument("--no-ramp", action="store_true", help="skip the live device ramp")
    p.add_argument("--fhir-patient-days", type=int, default=1000)
    p.add_argument("--fhir-bouts", type=int, default=40, help="walking bouts per day in the FHIR export")
    p.add_argument("--out", type=Path, default=None, help="also write the records here (JSON)")
    p.add_argument("--work-dir", type=Path, default=Path("bench-out/serve_scale"))


def record(metric: str, value, unit: str, **kw) -> dict:
    r = {"metric": metric, "value": value, "unit": unit, "cores": os.cpu_count(), **kw}
    print(json.dumps(r), flush=True)
    return r


# -- engines ---------------------------------------------------------------------------------


def fresh_database(url: str) -> str:
    import psycopg

    from ..serve.storage_pg import normalise_url

    base, _, _ = normalise_url(url).rpartition("/")
    name = "kt_bench_" + uuid.uuid4().hex[:10]
    with psycopg.connect(base.replace("postgresql+psycopg://", "postgresql://") + "/postgres", autocommit=True) as c:
        c.execute(f'CREATE DATABASE "{name}"')
    return f"{base}/{name}"


def purge_nats(url: str) -> None:
    """Drop the bus's stream and buckets so each run starts empty."""
    import asyncio

    import nats

    from ..serve import bus_nats

    async def _purge() -> None:
        nc = await nats.connect(url)
        js = nc.jetstream()
        for name in (bus_nats.STREAM, *(f"KV_{b}" for b in (bus_nats.LEASES, bus_nats.PATIENTS, bus_nats.WORKERS))):
            try:
                await js.delete_stream(name)
            except Exception:  # noqa: BLE001 - not there yet
                pass
        await nc.close()

    asyncio.run(_purge())


class Worker:
    def __init__(self, db: str, nats_url: str, work: Path, name: str, cpu: int | None) -> None:
        self.name = name
        cmd = [sys.executable, "-m", "kinetrack.serve.roles", "worker", "--database", db, "--nats", nats_url]
        cmd += ["--data-dir", str(work / name), "--worker-id", name, "--threads", "1"]
        pre = (lambda: os.sched_setaffinity(0, {cpu})) if cpu is not None else None
        self.proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=open(work / f"{name}.log", "ab"), text=True, preexec_fn=pre
        )
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"worker {name} did not start: {(work / f'{name}.log').read_text()[-2000:]}")
        self.port = json.loads(line)["port"]

    def cpu_s(self) -> float:
        """User + system CPU seconds of the worker process so far (/proc)."""
        fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def stats(self, reset: bool = False, counts: bool = False) -> dict:
        url = f"http://127.0.0.1:{self.port}/stats?reset={int(reset)}&counts={int(counts)}"
        with urllib.request.urlopen(url, timeout=10) as r:
            return json.loads(r.read())

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


# -- load --------------------------------------------------------------------------------------


def device_chunks(seconds: int) -> list[bytes]:
    """`seconds` consecutive 1-s chunks of the one-node benchmark's device stream (bench/serve.py:
    the simulator's walking as 100-Hz imu28 frames), so the two benchmarks load alike."""
    from .serve import FRAME, imu_stream

    raw, _ = imu_stream(float(seconds))
    step = int(RATE_HZ * CHUNK_S) * FRAME
    return [raw[i : i + step] for i in range(0, min(len(raw), step * seconds), step)]


def register(storage, ids: list[str], start_utc: float) -> None:
    for pid in ids:
        storage.create_patient(pid, pid, "UTC", "lower_back", PROFILE)
        storage.create_device(f"d-{pid}", pid, "bench", None)
        storage.upsert_stream(f"d-{pid}", "s1", pid, start_utc, PROFILE, "lower_back")


def run_step(ing, ids: list[str], chunks: list[bytes], first: int, last: int, skew: bool = False) -> dict:
    """Chunks first..last-1 of every device (each `skew_of` later with `skew`), one per CHUNK_S
    per device, phases spread over the period; returns the ingest acknowledgement latencies."""
    n = len(ids)
    ack_ms: list[float] = []
    lock = threading.Lock()
    t0 = time.monotonic() + 0.2
    pending = []
    shas = {}
    for k, base in enumerate(range(first, last)):
        for i, pid in enumerate(ids):
            seq = base + (skew_of(i) if skew else 0)
            data = chunks[seq]
            sha = shas.get(seq) or shas.setdefault(seq, hashlib.sha256(data).hexdigest())
            delay = t0 + k * CHUNK_S + CHUNK_S * i / n - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            t_sub = time.monotonic()
            fut = ing.submit(f"d-{pid}", "s1", seq, seq * len(chunks[0]), sha, data, t_sub)

            def done(f, t_sub=t_sub) -> None:
                with lock:
                    ack_ms.append((time.monotonic() - t_sub) * 1e3)

            fut.add_done_callback(done)
            pending.append(fut)
    for f in pending:
        f.result(timeout=120)
    a = np.asarray(ack_ms)
    return {"sent": len(pending), "ack_p50_ms": float(np.percentile(a, 50)), "ack_p99_ms": float(np.percentile(a, 99))}


def skew_of(i: int) -> int:
    """Extra warm-up chunks of device i: devices stand at different points of the session's
    emission period, as devices started at different times do — else every stream would emit
    its settled epochs in the same second."""
    return i % int(LIVE_EMIT_EVERY_S)


def warm_up(ing, bus, workers, ids: list[str], chunks: list[bytes]) -> int:
    """Chunk 0 of every device (the workers lease the new patients), then chunks 1..
    LIVE_WARMUP_S (+ `skew_of`) as a backlog, until analysed: past the sessions' start-up (the
    first ≈ 30 s are held for calibration, then analysed at once), so a measured step times the
    live analysis, not the start-up. Returns the first chunk index to send (with skew=True)."""
    run_step(ing, ids, chunks, 0, 1)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not set(ids) <= set(bus.owners()):
        time.sleep(0.2)
    base = sum(w.stats(counts=True)["chunks_analysed"] for w in workers)
    warm = [
        ing.submit(f"d-{p}", "s1", q, q * len(chunks[0]), hashlib.sha256(chunks[q]).hexdigest(), chunks[q], 0.0)
        for i, p in enumerate(ids)
        for q in range(1, LIVE_WARMUP_S + 1 + skew_of(i))
    ]
    for f in warm:
        f.result(timeout=120)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if sum(w.stats(counts=True)["chunks_analysed"] for w in workers) - base >= len(warm):
            break
        time.sleep(0.5)
    return LIVE_WARMUP_S + 1


def measure(args, n_workers: int, chunks: list[bytes], records: list[dict]) -> None:
    from ..serve.bus_nats import NatsBus
    from ..serve.ingest import Ingest
    from ..serve.rawlog import RawLog
    from ..serve.roles import open_shared_storage

    work = args.work_dir / f"w{n_workers}"
    work.mkdir(parents=True, exist_ok=True)
    purge_nats(args.nats)
    db = fresh_database(args.database)
    storage = open_shared_storage(db)
    cpus = sorted(os.sched_getaffinity(0))
    pin = n_workers > 1 and len(cpus) >= n_workers
    workers = [Worker(db, args.nats, work, f"w{i}", cpus[i] if pin else None) for i in range(n_workers)]
    bus = NatsBus(args.nats, worker_id="bench-ingest")
    ing = Ingest(storage, RawLog(work / "ingest-raw"), bus)
    ing.start()
    best = 0
    try:
        for step, n in enumerate(int(x) for x in args.devices.split(",")):
            ids = [f"s{step}-{i:04d}" for i in range(n)]
            register(storage, ids, time.time())
            first = warm_up(ing, bus, workers, ids, chunks)
            for w in workers:
                w.stats(reset=True)
            t_start = time.monotonic()
            ingest = run_step(ing, ids, chunks, first, first + int(args.step_s), skew=True)
            expected = ingest["sent"]
            deadline = time.monotonic() + 3.0
            while True:
                st = [w.stats() for w in workers]
                done = sum(s["latency_n"] for s in st)
                if done >= 0.99 * expected or time.monotonic() > deadline:
                    break
                time.sleep(0.2)
            lat = [s for s in st if s["latency_n"]]
            p99 = max((s["latency_p99_ms"] for s in lat), default=None)
            p50 = float(np.median([s["latency_p50_ms"] for s in lat])) if lat else None
            sustained = done >= 0.99 * expected and p99 is not None and p99 <= args.p99_ms
            if sustained:
                best = n
            records.append(
                record(
                    "step",
                    n,
                    "devices",
                    workers=n_workers,
                    pinned=pin,
                    rate_hz=RATE_HZ,
                    chunks_sent=expected,
                    chunks_analysed=done,
                    e2e_p50_ms=p50,
                    e2e_p99_ms=p99,
                    ack_p50_ms=ingest["ack_p50_ms"],
                    ack_p99_ms=ingest["ack_p99_ms"],
                    wall_s=round(time.monotonic() - t_start, 2),
                    sustained=sustained,
                )
            )
            if not sustained:
                break
        records.append(
            record("devices", best, "devices", workers=n_workers, pinned=pin, rate_hz=RATE_HZ, p99_goal_ms=args.p99_ms)
        )
        if n_workers >= 2 and not args.no_takeover:
            first_step = int(args.devices.split(",")[0])
            records.append(takeover(storage, ing, bus, workers, chunks, best or first_step))
    finally:
        ing.stop()
        bus.close()
        for w in workers:
            w.stop()
        storage.engine.dispose()


def takeover(storage, ing, bus, workers, chunks, n: int) -> dict:
    """Kill -9 the busiest worker under a load of `n` devices; seconds until all its patients
    are analysed again by the others (their analysed seq moves past where it stood)."""
    ids = [f"k-{i:04d}" for i in range(n)]
    register(storage, ids, time.time())
    time.sleep(4.0)
    stop = threading.Event()

    def load() -> None:
        seq = 0
        while not stop.is_set() and seq < len(chunks):
            t = time.monotonic()
            for pid in ids:
                d = chunks[seq]
                ing.submit(
                    f"d-{pid}", "s1", seq, seq * len(chunks[0]), hashlib.sha256(d).hexdigest(), d, time.monotonic()
                )
            seq += 1
            time.sleep(max(0.0, CHUNK_S - (time.monotonic() - t)))

    th = threading.Thread(target=load, daemon=True)
    th.start()
    time.sleep(6.0)
    st = {w.name: w.stats() for w in workers}
    victim = max(workers, key=lambda w: len([p for p in st[w.name]["owned"] if p in ids]))
    theirs = [p for p in st[victim.name]["owned"] if p in ids]
    survivors = [w for w in workers if w is not victim]
    t_kill = time.monotonic()
    victim.proc.kill()
    victim.proc.wait()
    resumed_at = None
    seqs = st[victim.name]["analysed_seq"]
    base = {p: -1 if seqs.get(p) is None else int(seqs[p]) for p in theirs}
    while time.monotonic() - t_kill < 60:
        got: dict[str, int] = {}
        for w in survivors:
            got.update({k: v for k, v in w.stats()["analysed_seq"].items() if v is not None})
        if all(got.get(p, -1) > base[p] for p in theirs):
            resumed_at = time.monotonic()
            break
        time.sleep(0.1)
    stop.set()
    th.join(30)
    return record(
        "takeover_s",
        None if resumed_at is None else round(resumed_at - t_kill, 2),
        "s",
        devices=n,
        patients_moved=len(theirs),
        lease_ttl_s=LEASE_TTL_S,
        what="SIGKILL of the busiest worker to all its patients analysed again by the survivor",
    )


def live_compare(args, chunks: list[bytes], records: list[dict]) -> None:
    """The same live load — `--live-devices` devices × `--live-s` one-second chunks at real
    time, the same bytes and schedule — through ingest → JetStream → 1 worker, then → 2 workers
    (pinned to a core each). Per configuration: chunks analysed by the end of the load + 5 s,
    end-to-end latency (stored by JetStream → analysed), the workers' CPU-s per chunk and this
    process's (load generator + ingest) CPU-s per chunk, which says whether ingest or the
    analysis is the bottleneck on this machine."""
    from ..serve.bus_nats import NatsBus
    from ..serve.ingest import Ingest
    from ..serve.rawlog import RawLog
    from ..serve.roles import open_shared_storage

    n_dev, n_s = args.live_devices, int(args.live_s)
    cpus = sorted(os.sched_getaffinity(0))
    out: dict[int, dict] = {}
    for n_w in (1, 2):
        work = args.work_dir / f"live{n_w}"
        work.mkdir(parents=True, exist_ok=True)
        purge_nats(args.nats)
        db = fresh_database(args.database)
        storage = open_shared_storage(db)
        pin = n_w > 1 and len(cpus) >= n_w
        wk = [Worker(db, args.nats, work, f"l{n_w}-{i}", cpus[i] if pin else None) for i in range(n_w)]
        bus = NatsBus(args.nats, worker_id="bench-live")
        ing = Ingest(storage, RawLog(work / "ingest-raw"), bus)
        ing.start()
        try:
            ids = [f"l{n_w}-{i:04d}" for i in range(n_dev)]
            register(storage, ids, time.time())
            first = warm_up(ing, bus, wk, ids, chunks)
            base = [w.stats(reset=True, counts=True)["chunks_analysed"] for w in wk]
            cpu0, me0 = [w.cpu_s() for w in wk], time.process_time()
            t0 = time.monotonic()
            sent = run_step(ing, ids, chunks, first, first + n_s, skew=True)
            me = time.process_time() - me0
            end = time.monotonic() + 5.0
            while time.monotonic() < end:
                got = sum(w.stats(counts=True)["chunks_analysed"] - b for w, b in zip(wk, base))
                if got >= sent["sent"]:
                    break
                time.sleep(0.5)
            wall = time.monotonic() - t0
            cpu = [w.cpu_s() - c for w, c in zip(wk, cpu0)]
            st = [w.stats() for w in wk]
            got = sum(x["chunks_analysed"] - b for x, b in zip(st, base))
            lat = [x for x in st if x["latency_n"]]
            r = {
                "chunks_sent": sent["sent"],
                "chunks_analysed": got,
                "analysed_per_s": round(got / wall, 1),
                "e2e_p50_ms": float(np.median([x["latency_p50_ms"] for x in lat])) if lat else None,
                "e2e_p99_ms": max((x["latency_p99_ms"] for x in lat), default=None),
                "ack_p99_ms": round(sent["ack_p99_ms"], 1),
                "worker_cpu_ms_per_chunk": round(1e3 * sum(cpu) / max(1, got), 3),
                "ingest_cpu_ms_per_chunk": round(1e3 * me / max(1, sent["sent"]), 3),
            }
            out[n_w] = r
            records.append(record("live", n_dev, "devices", workers=n_w, pinned=pin, rate_hz=RATE_HZ, **r))
        finally:
            ing.stop()
            bus.close()
            for w in wk:
                w.stop()
            storage.engine.dispose()
    one, two = out[1], out[2]
    records.append(
        record(
            "live_two_vs_one_worker",
            round(two["chunks_analysed"] / max(1, one["chunks_analysed"]), 3),
            "ratio",
            what="chunks analysed under the same live load, 2 workers / 1 worker (1.0 = both kept up)",
            devices=n_dev,
            p99_ms_one=one["e2e_p99_ms"],
            p99_ms_two=two["e2e_p99_ms"],
            worker_cpu_ms_per_chunk_one=one["worker_cpu_ms_per_chunk"],
            worker_cpu_ms_per_chunk_two=two["worker_cpu_ms_per_chunk"],
            ingest_cpu_ms_per_chunk=one["ingest_cpu_ms_per_chunk"],
        )
    )


def drain(args, chunks: list[bytes], records: list[dict]) -> None:
    """Analysis capacity without the ingest path: a backlog of `--drain-devices` devices ×
    `--drain-s` one-second chunks, analysed (a) by the one-node pool with one thread, fed
    directly, and (b) by 1 and 2 worker processes fed by JetStream. Reported per wall second
    (first to last analysed chunk) and per CPU second of the analysing process(es) — the machine
    is shared, so CPU seconds are the fair unit: chunks per CPU-second = devices one core keeps
    up with (each device sends 1 chunk/s), when latency is not the limit."""
    from ..serve.alerts import AlertService
    from ..serve.analysis import AnalysisPool
    from ..serve.bus import ChunkReady
    from ..serve.bus_nats import NatsBus
    from ..serve.config import ServeConfig
    from ..serve.hub import Hub
    from ..serve.rawlog import RawLog
    from ..serve.roles import open_shared_storage

    n_dev, n_s = args.drain_devices, int(args.drain_s)
    work = args.work_dir / "drain"
    work.mkdir(parents=True, exist_ok=True)
    total = n_dev * n_s

    def msgs(ids):
        return [ChunkReady(f"d-{p}", "s1", p, q, q, chunks[q], time.monotonic()) for q in range(n_s) for p in ids]

    # (a) one node: the service's own pool, one analysis thread, fed in-process.
    db = fresh_database(args.database)
    st = open_shared_storage(db)
    ids = [f"one-{i:04d}" for i in range(n_dev)]
    register(st, ids, time.time())
    cfg = ServeConfig(data_dir=work / "one", database_url=db, analysis_workers=1)

    class Timed(AnalysisPool):
        first = last = None

        def after_chunk(self, *a) -> None:
            super().after_chunk(*a)
            self.last = time.time()
            self.first = self.first or self.last

    # The one-node service's own alert path (AlertService, as Service wires it), like the workers'.
    pool = Timed(cfg, st, RawLog(work / "one" / "raw"), AlertService(cfg, st, Hub()))
    pool.start()
    batch = msgs(ids)
    t0 = time.monotonic()
    cpu0 = time.process_time()  # this process does nothing else meanwhile
    for m in batch:
        pool.submit(m)
    while pool.chunks_analysed < total and time.monotonic() - t0 < args.drain_timeout_s:
        time.sleep(0.05)
    cpu = time.process_time() - cpu0
    wall = (total - 1) / (pool.last - pool.first)
    pool.stop()
    st.engine.dispose()
    mode = "one-node pool, 1 thread"
    records.append(record("drain_rate", round(wall, 1), "chunks/s", mode=mode, chunks=total, rate_hz=RATE_HZ))
    records.append(record("drain_per_cpu", round(total / cpu, 1), "chunks/cpu-s", mode=mode, cpu_s=round(cpu, 2)))
    one = total / cpu
    rates = {}
    cpus = sorted(os.sched_getaffinity(0))
    for n_w in (1, 2):
        purge_nats(args.nats)
        db = fresh_database(args.database)
        st = open_shared_storage(db)
        ids = [f"w{n_w}-{i:04d}" for i in range(n_dev)]
        register(st, ids, time.time())
        bus = NatsBus(args.nats, worker_id="bench-drain")
        pin = n_w > 1 and len(cpus) >= n_w
        wk = [Worker(db, args.nats, work, f"d{n_w}-{i}", cpus[i] if pin else None) for i in range(n_w)]
        try:
            time.sleep(2.0)  # started, heartbeating, idle
            cpu0 = [w.cpu_s() for w in wk]
            batch = msgs(ids)
            t0 = time.monotonic()
            for i in range(0, len(batch), 500):
                bus.publish_batch(batch[i : i + 500])
            done = 0
            while done < total and time.monotonic() - t0 < args.drain_timeout_s:
                time.sleep(0.5)
                stats = [w.stats(counts=True) for w in wk]
                done = sum(x["chunks_analysed"] for x in stats)
            cpu = [w.cpu_s() - c for w, c in zip(wk, cpu0)]
            first = min(x["first_done_at"] for x in stats if x["first_done_at"])
            last = max(x["last_done_at"] for x in stats if x["last_done_at"])
            wall = (done - 1) / (last - first)
            # With a core per worker, capacity is the sum of each worker's chunks per CPU-second.
            per_cpu = sum(x["chunks_analysed"] / c for x, c in zip(stats, cpu) if c > 0)
        finally:
            for w in wk:
                w.stop()
            bus.close()
            st.engine.dispose()
        rates[n_w] = per_cpu
        mode = f"{n_w} worker process(es), 1 thread each"
        records.append(
            record("drain_rate", round(wall, 1), "chunks/s", mode=mode, pinned=pin, chunks=total, rate_hz=RATE_HZ)
        )
        records.append(
            record("drain_per_cpu", round(per_cpu, 1), "chunks/cpu-s", mode=mode, cpu_s=[round(c, 2) for c in cpu])
        )
    records.append(record("worker_vs_one_node", round(rates[1] / one, 3), "ratio", per="cpu-s", goal=">= 0.9"))
    records.append(
        record("two_vs_one_worker", round(rates[2] / rates[1], 3), "ratio", per="a core each", goal=">= 1.6")
    )


def fhir_export(patient_days: int, bouts_per_day: int) -> list[dict]:
    from datetime import datetime, timezone

    from ..analyse.summary import DICTIONARY
    from ..export import fhir

    rng = np.random.default_rng(0)
    days_per_patient = 10
    n_pat = max(1, patient_days // days_per_patient)
    t0 = time.perf_counter()
    total_bytes = 0
    entries = 0
    for p in range(n_pat):
        days = [
            {k: (d if k == "day" else float(rng.uniform(0, 100))) for k in DICTIONARY} for d in range(days_per_patient)
        ]
        bouts = []
        for d in range(days_per_patient):
            starts = np.sort(rng.uniform(0, 86000, bouts_per_day)) + d * 86400.0
            bouts += [{"start_s": float(s), "end_s": float(s) + 40.0, "n_steps": 70} for s in starts]
        alerts = [
            {"rule": "inactivity", "time_s": d * 86400.0 + 50000.0, "severity": "warning", "message": "inactive"}
            for d in range(days_per_patient)
        ]
        inp = fhir.ExportInput(
            patient=f"p{p:05d}",
            start=datetime(2026, 3, 1, tzinfo=timezone.utc),
            days=days,
            bouts=bouts,
            alerts=alerts,
            sensor=fhir.DeviceInfo(f"imu-{p}", "trunk IMU", "sensor"),
            gateway=fhir.DeviceInfo(f"gw-{p}", "gateway", "gateway"),
        )
        b = fhir.build_bundle(inp)
        entries += len(b["entry"])
        total_bytes += len(json.dumps(b, separators=(",", ":")).encode())
    wall = time.perf_counter() - t0
    pd = n_pat * days_per_patient
    return [
        record("fhir_export_s", round(wall, 3), "s", patient_days=pd, bouts_per_day=bouts_per_day, entries=entries),
        record("fhir_export_bytes", total_bytes, "bytes", patient_days=pd, per_patient_day=round(total_bytes / pd)),
    ]


def run(args) -> int:
    logging.basicConfig(level=logging.WARNING)
    args.work_dir.mkdir(parents=True, exist_ok=True)
    records: list[dict] = []
    chunks = device_chunks(
        int(max(args.step_s, args.drain_s, args.live_s, 40.0) + LIVE_WARMUP_S + LIVE_EMIT_EVERY_S) + 2
    )
    if not args.no_ramp:
        for n in (int(x) for x in args.workers.split(",")):
            measure(args, n, chunks, records)
    if args.live_devices:
        live_compare(args, chunks, records)
    if args.drain_devices:
        drain(args, chunks, records)
    by_w = {r["workers"]: r["value"] for r in records if r["metric"] == "devices"}
    if 1 in by_w and 2 in by_w and by_w[1]:
        records.append(record("two_worker_ratio", round(by_w[2] / by_w[1], 3), "ratio", one=by_w[1], two=by_w[2]))
    records += fhir_export(args.fhir_patient_days, args.fhir_bouts)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(records, indent=1))
    return 0
