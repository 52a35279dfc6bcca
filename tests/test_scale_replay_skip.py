"""A worker taking a patient over resumes from its checkpoint and is then delivered the patient's
chunks again from before it (the replay starts at the start hint less a margin, or at the
subject's first chunk after a failure). The chunks the checkpoint covers must be skipped —
neither analysed again nor held — and the first chunk after it must be analysed; the start hint
must reach back to the chunk after the checkpoint and not further than the checkpoint's own."""

from __future__ import annotations

import pytest

from kinetrack.serve.analysis import AnalysisPool, StreamWorker
from kinetrack.serve.bus import ChunkReady
from kinetrack.serve.config import ServeConfig
from kinetrack.serve.rawlog import RawLog
from kinetrack.serve.storage import open_storage
from test_scale_checkpoint import CHUNK_BYTES, PROFILE, NoEvents
from thesis_stream_oracle import oracle_encode, sent_packets

N_CHUNKS = 24  # two minutes: past the session's 30-s start-up, so epochs come out on both sides
CHECKPOINT_SEQ = 13  # the taken-over worker's checkpoint covers chunks 0..13


@pytest.fixture(scope="module")
def chunks() -> list[bytes]:
    ticks, data, _ = sent_packets("patient-day", 2, 1e9)
    raw = oracle_encode(ticks, data)
    return [raw[k : k + CHUNK_BYTES] for k in range(0, CHUNK_BYTES * N_CHUNKS, CHUNK_BYTES)]


def make_pool(tmp_path, name: str, pool_cls=AnalysisPool):
    url = f"sqlite:///{tmp_path}/{name}.sqlite"
    st = open_storage(url)
    st.create_patient("p1", "patient p1", "UTC", "lower_back", PROFILE)
    st.create_device("d1", "p1", "lab", None)
    st.upsert_stream("d1", "s1", "p1", 1.77e9, PROFILE, "lower_back")
    return pool_cls(ServeConfig(data_dir=tmp_path, database_url=url), st, RawLog(tmp_path / f"raw-{name}"), NoEvents())


def msg(q: int, data: bytes) -> ChunkReady:
    return ChunkReady("d1", "s1", "p1", q, q, data, 0.0)


def outputs(st) -> tuple[list, list]:
    epochs = [(e["kind"], e["time_utc"], e["data"]) for e in st.list_epochs("p1", None, None, None, None, 10**6).items]
    events = [(e["kind"], e["time_utc"]) for e in st.list_events("p1", None, None, None, 10**6).items]
    return epochs, events


def test_takeover_replay_skips_what_the_checkpoint_covers(tmp_path, chunks):
    ref = make_pool(tmp_path, "ref")
    w = StreamWorker(ref, "d1", "s1")
    for q, data in enumerate(chunks):
        w.offer(msg(q, data))
    ref_epochs, ref_events = outputs(ref.storage)
    assert len(ref_epochs) > 0

    # The old owner analysed chunks 0..CHECKPOINT_SEQ and checkpointed, then died.
    pool = make_pool(tmp_path, "takeover")
    old = StreamWorker(pool, "d1", "s1")
    for q in range(CHECKPOINT_SEQ + 1):
        old.offer(msg(q, chunks[q]))
    old.checkpoint_now()
    assert pool.storage.load_checkpoint("d1", "s1")["seq"] == CHECKPOINT_SEQ

    # The new owner resumes from the checkpoint; the bus replays the subject from its start.
    new = StreamWorker(pool, "d1", "s1")
    assert new.seq == CHECKPOINT_SEQ
    fed: list[bytes] = []
    real_feed = new.session.feed_bytes

    def recording_feed(data: bytes):
        fed.append(bytes(data))
        return real_feed(data)

    new.session.feed_bytes = recording_feed
    for q in range(CHECKPOINT_SEQ + 1):
        new.offer(msg(q, chunks[q]))
    # Covered chunks are dropped on arrival: not analysed, not held (held ones would count as a
    # backlog and push the stream out of the live lane).
    assert fed == []
    assert new.pending == {} and new.pending_bytes == 0
    assert not new.catching_up()
    for q in range(CHECKPOINT_SEQ + 1, N_CHUNKS):
        new.offer(msg(q, chunks[q]))
    # Exactly the chunks after the checkpoint were analysed, each once and in order.
    assert b"".join(fed) == b"".join(chunks[CHECKPOINT_SEQ + 1 :])
    assert new.seq == N_CHUNKS - 1 and new.pending == {}
    assert outputs(pool.storage) == (ref_epochs, ref_events)


def test_start_hint_reaches_the_chunk_after_the_checkpoint(tmp_path, chunks):
    pytest.importorskip("nats", reason="nats-py not installed")  # WorkerPool lives beside the NATS bus
    from kinetrack.serve.roles import WorkerPool

    pool = make_pool(tmp_path, "hint", WorkerPool)
    st = pool.storage
    assert pool.start_hint("p1") is None  # no state yet: replay from the subject's start
    received_at = [1.77e9 + 10.0 * q for q in range(N_CHUNKS)]  # as ingest indexed them
    st.commit_chunks(
        [
            {
                "device_id": "d1",
                "stream": "s1",
                "seq": q,
                "byte_offset": q * CHUNK_BYTES,
                "length": CHUNK_BYTES,
                "sha256": "0" * 64,
                "segment": 0,
                "position": q,
                "received_at": t,
            }
            for q, t in enumerate(received_at)
        ],
        [],
        [],
        [],
    )
    w = StreamWorker(pool, "d1", "s1")
    for q in range(CHECKPOINT_SEQ + 1):
        w.offer(msg(q, chunks[q]))
    w.checkpoint_now()
    # From the checkpoint in the database (this worker holds no state for the stream).
    hint = pool.start_hint("p1")
    assert received_at[CHECKPOINT_SEQ] <= hint <= received_at[CHECKPOINT_SEQ + 1]
    # From the in-memory state when this worker has one (it is ahead of its checkpoint).
    for q in range(CHECKPOINT_SEQ + 1, CHECKPOINT_SEQ + 4):
        w.offer(msg(q, chunks[q]))
    pool._workers[("d1", "s1")] = w
    hint = pool.start_hint("p1")
    assert received_at[CHECKPOINT_SEQ + 3] <= hint <= received_at[CHECKPOINT_SEQ + 4]
