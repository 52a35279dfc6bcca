"""The rig and the load of `kinetrack bench serve_scale`: JSON records, a fresh PostgreSQL database
and an empty NATS bus per run, worker processes (`Worker`), the device chunks and their
registration, and the paced send of a step of chunks through `Ingest` (with the warm-up past
the sessions' start-up)."""

from __future__ import annotations

import hashlib
import json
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

from ..serve.live import LIVE_EMIT_EVERY_S
from .serve import RATE_HZ  # the one-node benchmark's device rate (100 Hz)

PROFILE = "modern-imu"
CHUNK_S = 1.0
LIVE_WARMUP_S = 35  # chunks sent before a live measurement: past the session's 30-s start-up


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


def warm_up(ing, bus, workers, ids: list[str], chunks: list[bytes], status: dict | None = None) -> int:
    """Chunk 0 of every device (the workers lease the new patients), then chunks 1..
    LIVE_WARMUP_S (+ `skew_of`) as a backlog, until analysed: past the sessions' start-up (the
    first ≈ 30 s are held for calibration, then analysed at once), so a measured step times the
    live analysis, not the start-up. Returns the first chunk index to send (with skew=True);
    `status` gets `warmup_complete` (False: the workers had not analysed the whole backlog by
    the deadline, so the step that follows also times the rest of it) and `warmup_s`."""
    t0 = time.monotonic()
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
    deadline = time.monotonic() + 60 + len(warm) / 50.0  # ≥ 50 chunks/s of backlog analysis
    complete = False
    while time.monotonic() < deadline:
        if sum(w.stats(counts=True)["chunks_analysed"] for w in workers) - base >= len(warm):
            complete = True
            break
        time.sleep(0.5)
    if status is not None:
        status.update(warmup_complete=complete, warmup_s=round(time.monotonic() - t0, 1))
    return LIVE_WARMUP_S + 1
