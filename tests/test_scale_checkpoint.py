"""What a worker was given is kept: a stream analysed in one burst and then quiet is checkpointed
(a takeover resumes from its latest state), and an analysis failure on a NATS worker makes the
bus deliver the patient's chunks again instead of losing the ones the failed stream held."""

from __future__ import annotations

import time

import pytest

from kinetrack.serve import analysis
from kinetrack.serve.analysis import AnalysisPool, StreamWorker
from kinetrack.serve.bus import ChunkReady
from kinetrack.serve.config import ServeConfig
from kinetrack.serve.rawlog import RawLog
from kinetrack.serve.storage import open_storage
from thesis_stream_oracle import oracle_encode, sent_packets

PROFILE = "thesis-nelson2005"
CHUNK_BYTES = 3300  # five seconds of the thesis device
N_CHUNKS = 40


@pytest.fixture(scope="module")
def chunks() -> list[bytes]:
    ticks, data, _ = sent_packets("patient-day", 1, 1e9)
    raw = oracle_encode(ticks, data)
    return [raw[k : k + CHUNK_BYTES] for k in range(0, CHUNK_BYTES * N_CHUNKS, CHUNK_BYTES)]


class NoEvents:
    def analysed(self, worker, out, new_alerts, status) -> None:
        pass


def storage_with_patient(tmp_path):
    st = open_storage(f"sqlite:///{tmp_path}/db.sqlite")
    st.create_patient("p1", "patient p1", "UTC", "lower_back", PROFILE)
    st.create_device("d1", "p1", "lab", None)
    st.upsert_stream("d1", "s1", "p1", 1.77e9, PROFILE, "lower_back")
    return st


def wait(fn, timeout_s: float):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = fn()
        if v:
            return v
        time.sleep(0.05)
    return fn()


def test_burst_then_quiet_stream_is_checkpointed(tmp_path, chunks, monkeypatch):
    # Phase 0: the stream's first checkpoint is due a full checkpoint_every_s after it starts,
    # longer than the burst takes, so only the idle sweep can write it.
    monkeypatch.setattr(analysis.random, "random", lambda: 0.0)
    st = storage_with_patient(tmp_path)
    cfg = ServeConfig(data_dir=tmp_path, database_url=f"sqlite:///{tmp_path}/db.sqlite", checkpoint_every_s=1.5)
    pool = AnalysisPool(cfg, st, RawLog(tmp_path / "raw"), NoEvents())
    pool.start()
    try:
        t0 = time.monotonic()
        for q, data in enumerate(chunks):
            pool.submit(ChunkReady("d1", "s1", "p1", q, q, data, time.monotonic()))
        assert wait(lambda: pool.status.get("p1", {}).get("analysed_seq") == N_CHUNKS - 1, 30)
        burst_s = time.monotonic() - t0
        ck = wait(lambda: st.load_checkpoint("d1", "s1"), 5)
        assert ck is not None and ck["seq"] == N_CHUNKS - 1, (burst_s, ck and ck["seq"])
        # The sweep writes it once: a quiet stream is not checkpointed again and again.
        at = ck["updated_at"]
        time.sleep(2.0)
        assert st.load_checkpoint("d1", "s1")["updated_at"] == at
    finally:
        pool.stop()
        st.engine.dispose()


@pytest.mark.slow
def test_failed_analysis_on_nats_worker_replays_and_loses_nothing(tmp_path, chunks, nats_server, monkeypatch):
    pytest.importorskip("nats", reason="nats-py not installed")
    from kinetrack.serve.bus_nats import NatsBus
    from kinetrack.serve.roles import WorkerPool

    st = storage_with_patient(tmp_path)
    url = f"sqlite:///{tmp_path}/db.sqlite"
    # The reference: the same chunks through one process, no failure.
    ref_st = open_storage(f"sqlite:///{tmp_path}/ref.sqlite")
    ref_st.create_patient("p1", "patient p1", "UTC", "lower_back", PROFILE)
    ref_st.create_device("d1", "p1", "lab", None)
    ref_st.upsert_stream("d1", "s1", "p1", 1.77e9, PROFILE, "lower_back")
    ref_w = StreamWorker(
        AnalysisPool(ServeConfig(data_dir=tmp_path, database_url=url), ref_st, RawLog(tmp_path / "r"), NoEvents()),
        "d1",
        "s1",
    )
    for q, data in enumerate(chunks):
        ref_w.offer(ChunkReady("d1", "s1", "p1", q, q, data, 0.0))
    ref_epochs = [e["time_utc"] for e in ref_st.list_epochs("p1", None, None, None, None, 100000).items]
    assert ref_epochs

    ingest = NatsBus(nats_server.url, worker_id="ingest")
    ingest.publish_batch([ChunkReady("d1", "s1", "p1", q, q, d, time.monotonic()) for q, d in enumerate(chunks)])

    # One analysis failure mid-stream (as a database error would be): the pool drops that
    # stream's worker and the chunks it held; the bus must deliver them again.
    real_feed, calls = StreamWorker.feed, {"n": 0}

    def feed_failing_once(self, seqs, data):
        calls["n"] += 1
        if calls["n"] == 2:
            raise RuntimeError("injected analysis failure")
        return real_feed(self, seqs, data)

    monkeypatch.setattr(StreamWorker, "feed", feed_failing_once)
    cfg = ServeConfig(data_dir=tmp_path, database_url=url, checkpoint_every_s=1.0, analysis_workers=1)
    pool = WorkerPool(cfg, st, RawLog(tmp_path / "raw"), NoEvents())
    bus = NatsBus(nats_server.url, worker_id="w1", lease_ttl_s=2.0)
    pool.bus = bus
    pool.start()
    bus.consume(pool.submit)
    try:
        assert wait(lambda: pool.status.get("p1", {}).get("analysed_seq") == N_CHUNKS - 1, 60), (
            pool.status.get("p1", {}).get("analysed_seq"),
            pool.errors,
            bus.replays,
        )
        assert pool.errors == 1 and bus.replays >= 1
        got = [e["time_utc"] for e in st.list_epochs("p1", None, None, None, None, 100000).items]
        assert got == ref_epochs  # every epoch once, as in the run without a failure
    finally:
        bus.close()
        ingest.close()
        pool.stop()
        st.engine.dispose()
        ref_st.engine.dispose()
