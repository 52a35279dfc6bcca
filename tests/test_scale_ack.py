"""Ingest acknowledges a chunk only once JetStream stored it: with nats-server killed, a chunk
is refused (nothing committed, nothing acknowledged) and the stream's acknowledged seq stays
put; after the server restarts on its store, the re-sent chunk is stored, and both chunks are
on the stream exactly once."""

from __future__ import annotations

import asyncio
import hashlib
import time

import pytest

pytest.importorskip("nats", reason="nats-py not installed")
pytest.importorskip("psycopg", reason="psycopg not installed")

from kinetrack.serve.bus_nats import STREAM, NatsBus
from kinetrack.serve.ingest import Ingest
from kinetrack.serve.rawlog import RawLog
from kinetrack.serve.storage import open_storage


def submit(ing, seq: int, data: bytes, offset: int):
    return ing.submit("d1", "s1", seq, offset, hashlib.sha256(data).hexdigest(), data, time.monotonic())


def stream_seqs(url: str) -> list[int]:
    import nats

    async def read() -> list[int]:
        nc = await nats.connect(url)
        js = nc.jetstream()
        info = await js.stream_info(STREAM)
        out = []
        for i in range(info.state.first_seq, info.state.last_seq + 1):
            m = await js.get_msg(STREAM, i)
            out.append(int(m.headers["kt-seq"]))
        await nc.close()
        return out

    return asyncio.run(read())


def test_no_ack_without_jetstream(tmp_path, postgres_url, nats_server):
    st = open_storage(postgres_url)
    st.create_patient("p1", "P", "UTC", "lower_back", "thesis-nelson2005")
    st.create_device("d1", "p1", "", None)
    st.upsert_stream("d1", "s1", "p1", None, "thesis-nelson2005", "lower_back")
    bus = NatsBus(nats_server.url, publish_timeout_s=1.5)
    ing = Ingest(st, RawLog(tmp_path / "raw"), bus)
    ing.start()
    a, b = b"a" * 660, b"b" * 660
    try:
        assert submit(ing, 0, a, 0).result(timeout=30)["status"] == "stored"
        nats_server.kill()
        with pytest.raises(Exception) as refused:
            submit(ing, 1, b, 660).result(timeout=30)
        assert "BusUnavailable" in str(refused.value)  # the bus refused: a 5xx the gateway retries
        assert st.get_stream("d1", "s1")["ack_seq"] == 0  # nothing committed for chunk 1
        assert st.get_chunk("d1", "s1", 1) is None
        nats_server.start()
        deadline = time.monotonic() + 30
        while True:  # the gateway re-sends until the bus is back
            try:
                r = submit(ing, 1, b, 660).result(timeout=30)
                break
            except Exception:
                assert time.monotonic() < deadline, "never stored after NATS came back"
                time.sleep(0.5)
        assert r["status"] == "stored" and r["ack_seq"] == 1
        assert stream_seqs(nats_server.url) == [0, 1]
    finally:
        ing.stop()
        bus.close()
        st.engine.dispose()
