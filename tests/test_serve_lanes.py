"""The analysis pool's lanes (serve/analysis.py): a stream catching up on a backlog is analysed
in small pieces that give way to live streams — a live chunk waits for at most the one backlog
piece in progress — and a stream someone watches live takes its turn before the others. Order
and piece sizes are asserted (what the scheduler decides), not times. A real SQLite store and
raw log in a temp dir; the benchmark's 100-Hz imu28 walking stream as the data."""

from __future__ import annotations

import threading
import time

import pytest

from kinetrack.serve.analysis import BACKLOG_BYTES, BACKLOG_PIECE_BYTES, MAX_FEED_BYTES, AnalysisPool, StreamWorker
from kinetrack.serve.bus import ChunkReady
from kinetrack.serve.config import ServeConfig
from kinetrack.serve.rawlog import RawLog
from kinetrack.serve.storage import open_storage

PROFILE = "modern-imu"
LIVE_BYTES = 2800  # one second of 100-Hz imu28 frames
BACKLOG_CHUNK = 1 << 16  # as the gateway cuts a backlog
BACKLOG_CHUNKS = 24  # ≈ 9 min at 100 Hz, six times BACKLOG_BYTES


@pytest.fixture(scope="module")
def raw() -> bytes:
    from kinetrack.bench.serve import imu_stream

    return imu_stream(600.0)[0]


class Recorder:
    """The pool's events hook: what was analysed, in order, and a hub that says who is watched."""

    def __init__(self, watched: set[str] | None = None) -> None:
        self.log: list[tuple[str, int, int]] = []  # (stream, last seq, bytes of the piece)
        self.lock = threading.Lock()
        self.hub = self
        self._watched = watched or set()

    def watched(self) -> set[str]:
        return set(self._watched)

    def analysed(self, worker, out, new_alerts, status) -> None:
        pass


class Pool(AnalysisPool):
    """The real pool, its StreamWorkers' pieces recorded (stream, seq done, bytes fed)."""

    def after_chunk(self, w: StreamWorker, seqs, out, new_alerts, epochs) -> None:
        super().after_chunk(w, seqs, out, new_alerts, epochs)
        with self.events.lock:
            self.events.log.append((w.stream, w.seq, w.last_piece_bytes))


def setup(tmp_path, streams: list[str], watched: set[str] | None = None, workers: int = 1):
    st = open_storage(f"sqlite:///{tmp_path}/db.sqlite")
    for i, s in enumerate(streams):
        st.create_patient(f"p{i}", f"patient {i}", "UTC", "lower_back", PROFILE)
        st.create_device(f"d{i}", f"p{i}", "lab", None)
        st.upsert_stream(f"d{i}", s, f"p{i}", 1.77e9, PROFILE, "lower_back")
    cfg = ServeConfig(data_dir=tmp_path, database_url=f"sqlite:///{tmp_path}/db.sqlite", analysis_workers=workers)
    return st, Pool(cfg, st, RawLog(tmp_path / "raw"), Recorder(watched))


def wait(fn, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if fn():
            return True
        time.sleep(0.01)
    return bool(fn())


@pytest.mark.slow
def test_backlog_gives_way_to_a_live_stream(tmp_path, raw):
    st, pool = setup(tmp_path, ["backlog", "live"])
    ev = pool.events
    backlog = [raw[k : k + BACKLOG_CHUNK] for k in range(0, BACKLOG_CHUNK * BACKLOG_CHUNKS, BACKLOG_CHUNK)]
    live_at = BACKLOG_CHUNK * BACKLOG_CHUNKS  # the live device streams later bytes of the same day
    assert len(raw) >= live_at + 8 * LIVE_BYTES and sum(map(len, backlog)) > BACKLOG_BYTES
    for q, data in enumerate(backlog):  # the whole backlog is acknowledged before analysis starts
        pool.submit(ChunkReady("d0", "backlog", "p0", q, q, data, time.monotonic()))
    pool.start()
    try:
        waited = []  # backlog pieces analysed between a live chunk's arrival and its analysis
        for q in range(8):
            data = raw[live_at + q * LIVE_BYTES : live_at + (q + 1) * LIVE_BYTES]
            with ev.lock:
                before = sum(1 for s, _, _ in ev.log if s == "backlog")
            pool.submit(ChunkReady("d1", "live", "p1", q, q, data, time.monotonic()))
            assert wait(lambda q=q: any(s == "live" and seq == q for s, seq, _ in ev.log), 60)
            with ev.lock:
                at = next(i for i, (s, seq, _) in enumerate(ev.log) if s == "live" and seq == q)
                waited.append(sum(1 for s, _, _ in ev.log[:at] if s == "backlog") - before)
        assert wait(lambda: pool.status.get("p0", {}).get("analysed_seq") == BACKLOG_CHUNKS - 1, 120)
    finally:
        pool.stop()
        st.engine.dispose()
    pieces = [n for s, _, n in ev.log if s == "backlog"]
    # The live stream was served while the backlog was still being worked off ...
    first_live = next(i for i, (s, _, _) in enumerate(ev.log) if s == "live")
    last_backlog = max(i for i, (s, _, _) in enumerate(ev.log) if s == "backlog")
    assert first_live < last_backlog
    # ... each live chunk waiting for at most the one backlog piece in progress,
    assert max(waited) <= 1, waited
    # and the backlog was fed in small pieces while far behind (one 64-KiB gateway chunk is
    # several; its last BACKLOG_BYTES go in the live lane's bigger pieces), in order.
    far = (BACKLOG_CHUNKS * BACKLOG_CHUNK - BACKLOG_BYTES) // BACKLOG_PIECE_BYTES
    assert max(pieces[:far]) <= BACKLOG_PIECE_BYTES < MAX_FEED_BYTES, (far, pieces)
    assert sum(pieces) == sum(len(c) for c in backlog)
    seqs = [seq for s, seq, _ in ev.log if s == "backlog"]
    assert seqs == sorted(seqs) and seqs[-1] == BACKLOG_CHUNKS - 1


def test_a_watched_stream_goes_first(tmp_path, raw):
    names = [f"s{i}" for i in range(6)]
    st, pool = setup(tmp_path, names, watched={"p5"})  # the last stream to arrive is watched
    for i, name in enumerate(names):
        for q in range(2):
            off = (i * 2 + q) * LIVE_BYTES
            pool.submit(ChunkReady(f"d{i}", name, f"p{i}", q, q, raw[off : off + LIVE_BYTES], time.monotonic()))
    pool.start()
    try:
        assert wait(lambda: len(pool.events.log) >= len(names), 60)
    finally:
        pool.stop()
        st.engine.dispose()
    assert pool.events.log[0][0] == "s5", pool.events.log
    assert {s for s, _, _ in pool.events.log} == set(names)
