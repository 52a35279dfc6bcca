"""`kinetrack bench serve --parts`: the server's parts in this process, CPU time per chunk.

The whole-server figures of `bench serve` are wall-clock latencies and one process's CPU on a
shared machine, where neighbours' load moves them by tens of percent from run to run. These
time each part alone with `time.process_time` (this process's CPU, all its threads), so a
change to one part shows: the ingest committer (group commit to the raw log with fsync and the
SQLite index, `devices` streams of 1-s 100-Hz imu28 chunks submitted together, each resolved
durable), the analysis pool (`devices` streams' Sessions with the server's live settings, their
outputs stored, chunks handed over in real-time order as fast as the pool takes them) and one
Session alone (feed_bytes per 1-s chunk). Records as JSON lines like `bench serve`."""

from __future__ import annotations

import hashlib
import tempfile
import time
from pathlib import Path

FRAME = 28
CHUNK_BYTES = 100 * FRAME  # 1 s of 100-Hz imu28


class _NoEvents:
    """The pool's after-chunk hook doing nothing (no WebSocket, no alerts service)."""

    def analysed(self, worker, out, new_alerts, status) -> None:
        pass


def _storage(tmp: Path, devices: int):
    from ..serve.storage import open_storage

    st = open_storage(f"sqlite:///{tmp}/db.sqlite")
    for i in range(devices):
        st.create_patient(f"p{i}", f"part {i}", "UTC", "lower_back", "modern-imu")
        st.create_device(f"d{i}", f"p{i}", "", None)
        st.upsert_stream(f"d{i}", "s", f"p{i}", 1.77e9, "modern-imu", "lower_back")
    return st


def ingest_ms_per_chunk(devices: int = 50, chunks: int = 60) -> float:
    from ..serve.bus import InProcessBus
    from ..serve.ingest import Ingest
    from ..serve.rawlog import RawLog

    tmp = Path(tempfile.mkdtemp(prefix="kt-bench-parts-"))
    st = _storage(tmp, devices)
    bus = InProcessBus()
    bus.consume(lambda msg: None)
    ing = Ingest(st, RawLog(tmp / "raw"), bus)
    ing.start()
    data = bytes(CHUNK_BYTES)
    sha = hashlib.sha256(data).hexdigest()
    try:
        c0 = time.process_time()
        for k in range(chunks):
            futs = [ing.submit(f"d{i}", "s", k, k * CHUNK_BYTES, sha, data, time.monotonic()) for i in range(devices)]
            for f in futs:
                f.result()
        return (time.process_time() - c0) / (devices * chunks) * 1e3
    finally:
        ing.stop()
        st.engine.dispose()


def pool_ms_per_chunk(raw: bytes, devices: int = 20, seconds: int = 120) -> float:
    from ..serve.analysis import AnalysisPool
    from ..serve.bus import ChunkReady
    from ..serve.config import ServeConfig
    from ..serve.rawlog import RawLog

    tmp = Path(tempfile.mkdtemp(prefix="kt-bench-parts-"))
    st = _storage(tmp, devices)
    cfg = ServeConfig(data_dir=tmp, database_url=f"sqlite:///{tmp}/db.sqlite")
    pool = AnalysisPool(cfg, st, RawLog(tmp / "raw"), _NoEvents())
    pool.start()
    try:
        c0 = time.process_time()
        for k in range(seconds):
            part = raw[k * CHUNK_BYTES : (k + 1) * CHUNK_BYTES]
            for i in range(devices):
                pool.submit(ChunkReady(f"d{i}", "s", f"p{i}", k, k, part, time.monotonic()))
            time.sleep(0.005)
        while pool.chunks_analysed < devices * seconds:
            time.sleep(0.005)
        return (time.process_time() - c0) / (devices * seconds) * 1e3
    finally:
        pool.stop()
        st.engine.dispose()


def session_ms_per_chunk(raw: bytes) -> float:
    from ..serve.live import load_rules, session_settings
    from ..session import Session

    s = Session(profile="modern-imu", settings=session_settings({"tz": "UTC"}, 1.77e9, load_rules(None)))
    c0 = time.process_time()
    n = 0
    for k in range(0, len(raw) - CHUNK_BYTES + 1, CHUNK_BYTES):
        s.feed_bytes(raw[k : k + CHUNK_BYTES])
        n += 1
    return (time.process_time() - c0) / n * 1e3


def run_parts(emit, records: list) -> None:
    """Emit the three part figures (`emit(records, metric, value, unit, **ctx)`)."""
    import os

    from .serve import imu_stream

    raw, _ = imu_stream(1500.0)
    load = os.getloadavg()[0]
    emit(records, "part_ingest_cpu_ms_per_chunk", ingest_ms_per_chunk(), "ms", devices=50, load_average_1min=load)
    emit(records, "part_pool_cpu_ms_per_chunk", pool_ms_per_chunk(raw), "ms", devices=20, seconds=120)
    emit(records, "part_session_cpu_ms_per_chunk", session_ms_per_chunk(raw), "ms", stream_s=1500)
