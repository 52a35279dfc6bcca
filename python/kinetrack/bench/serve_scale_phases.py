"""The measured phases of `kinetrack bench serve_scale`: the device ramp per worker count
(`measure`), the kill -9 takeover, the fixed live load through 1 then 2 workers
(`live_compare`) and the backlog drain against the one-node pool (`drain`)."""

from __future__ import annotations

import hashlib
import os
import threading
import time

import numpy as np

from ..serve.bus_nats import LEASE_TTL_S
from .serve import RATE_HZ  # the one-node benchmark's device rate (100 Hz)
from .serve_scale_cpu import RoleCpu, bottleneck
from .serve_scale_load import (
    CHUNK_S,
    Worker,
    fresh_database,
    purge_nats,
    record,
    register,
    run_step,
    warm_up,
)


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
    roles = RoleCpu(args.nats, args.database, lambda: [w.proc.pid for w in workers if w.proc.poll() is None])
    best, failed = 0, False
    try:
        for step, n in enumerate(int(x) for x in args.devices.split(",")):
            ids = [f"s{step}-{i:04d}" for i in range(n)]
            register(storage, ids, time.time())
            warm: dict = {}
            first = warm_up(ing, bus, workers, ids, chunks, warm)
            for w in workers:
                w.stats(reset=True)
            t_start = time.monotonic()
            cpu0 = roles.snapshot()
            ingest = run_step(ing, ids, chunks, first, first + int(args.step_s), skew=True)
            expected = ingest["sent"]
            deadline = time.monotonic() + 3.0
            while True:
                st = [w.stats() for w in workers]
                done = sum(s["latency_n"] for s in st)
                if done >= 0.99 * expected or time.monotonic() > deadline:
                    break
                time.sleep(0.2)
            wall_s = time.monotonic() - t_start
            cpu1 = roles.snapshot()
            cpu = RoleCpu.per_chunk_ms(cpu0, cpu1, expected)
            lat = [s for s in st if s["latency_n"]]
            p99 = max((s["latency_p99_ms"] for s in lat), default=None)
            p50 = float(np.median([s["latency_p50_ms"] for s in lat])) if lat else None
            sustained = done >= 0.99 * expected and p99 is not None and p99 <= args.p99_ms
            if sustained and not failed:  # the largest step with every smaller one sustained too
                best = n
            failed = failed or not sustained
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
                    wall_s=round(wall_s, 2),
                    sustained=sustained,
                    **warm,
                    cpu_ms_per_chunk=cpu,
                    ingest_threads_ms_per_chunk=RoleCpu.ingest_threads_ms(cpu0, cpu1, expected),
                    **bottleneck(cpu, expected / wall_s, len(os.sched_getaffinity(0))),
                )
            )
            if not sustained and not args.full_ramp:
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
    resumed_at = owned_at = None
    seqs = st[victim.name]["analysed_seq"]
    base = {p: -1 if seqs.get(p) is None else int(seqs[p]) for p in theirs}
    while time.monotonic() - t_kill < 60:
        got: dict[str, int] = {}
        owned: set[str] = set()
        for w in survivors:
            now = w.stats()
            got.update({k: v for k, v in now["analysed_seq"].items() if v is not None})
            owned.update(now["owned"])
        if owned_at is None and set(theirs) <= owned:
            owned_at = time.monotonic()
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
        owned_s=None if owned_at is None else round(owned_at - t_kill, 2),  # leases taken (probe/TTL)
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
