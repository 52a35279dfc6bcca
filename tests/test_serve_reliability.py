"""Faults end to end: a real server subprocess, the real gateway uploader (source/uploader.py)
tailing a recording that grows while the test writes it. Offline spool then backlog, kill -9
of the server mid-ingest, and a full disk (RLIMIT_FSIZE on the server) — each checked against
the bytes written (none lost, none doubled) and the alerts of the simulated fall (exactly one).
The uploader's default transport is the server's WebSocket ingest; kill -9 and the full disk
run over both transports (the HTTP upload is the fallback)."""

from __future__ import annotations

import json
import resource
import threading
import time
from pathlib import Path

import httpx
import pytest

from kinetrack.serve.rawlog import RawLog
from kinetrack.serve.storage import open_storage
from kinetrack.source.uploader import DEFAULT_MAX_CHUNK_BYTES, Uploader
from serve_harness import CLIN_PW, Server, auth, fall_bytes, login, setup_data, wait_for

pytestmark = pytest.mark.slow
FAST = (0.05, 0.1, 0.2, 0.5)  # the gateway's backoff, shortened for the test


class FakeRecorder(threading.Thread):
    """Writes `data` into rec/raw.bin in pieces (as the recorder does: raw bytes first)."""

    def __init__(self, rec: Path, data: bytes, piece: int, every_s: float) -> None:
        super().__init__(daemon=True)
        rec.mkdir(parents=True)
        (rec / "meta.json").write_text(
            json.dumps(
                {"start_time_utc": "2026-12-24T08:00:00Z", "device": "thesis-nelson2005", "placement": "lower_back"}
            )
        )
        self.rec, self.data, self.piece, self.every_s = rec, data, piece, every_s
        self.written = 0

    def run(self) -> None:
        with open(self.rec / "raw.bin", "ab") as f:
            while self.written < len(self.data):
                f.write(self.data[self.written : self.written + self.piece])
                f.flush()
                self.written = min(len(self.data), self.written + self.piece)
                time.sleep(self.every_s)


def server_bytes(data_dir: Path, device: str = "d1") -> bytes:
    """The stream as the server stored it, chunk by chunk in seq order (offset-checked)."""
    st = open_storage(f"sqlite:///{data_dir / 'kinetrack.db'}")
    log = RawLog(data_dir / "raw")
    out = bytearray()
    for s in st.list_streams(did=device):
        rows = st.chunks_between(device, s["stream"], 0, 1 << 30)
        assert [r["seq"] for r in rows] == list(range(len(rows))), "seqs not contiguous"
        for r in rows:
            assert r["byte_offset"] == len(out)
            out += log.read(r["segment"], r["position"])[1]
    log.close()
    st.engine.dispose()
    return bytes(out)


def fall_alerts(url: str) -> list[dict]:
    t = login(url, "dr_a", CLIN_PW)
    items = httpx.get(f"{url}/api/v1/patients/p1/alerts", headers=auth(t)).json()["items"]
    return [a for a in items if a["rule"] == "fall"]


def test_offline_spool_then_backlog_loses_and_doubles_nothing(tmp_path):
    data = tmp_path / "data"
    tok = setup_data(data)
    srv = Server(data).start()
    port = srv.port
    srv.stop()  # the link is down before the gateway starts
    raw = fall_bytes() * 40  # ~0.9 MB: 40 falls' worth of bytes, written while offline
    rec = FakeRecorder(tmp_path / "rec", raw, 8192, 0.0)
    up = Uploader(f"http://127.0.0.1:{port}", tok["d1"], tmp_path / "spool", chunk_s=0.1, backoff_s=FAST)
    up.add_recording(rec.rec, live=True)
    rec.start()
    up.start()
    rec.join()
    time.sleep(1.0)
    assert up.stats["sent"] == 0 and up.stats["retries"] > 0  # offline: kept spooling
    srv.port = port
    srv.start()  # the link comes back
    try:
        for sp in up.streams:
            sp.live = False
        assert wait_for(up.idle, 60), up.last_error
        up.stop()
        got = server_bytes(data)
        assert got == raw  # 0 lost, 0 duplicated, in order
        # the backlog went out in big chunks, not 0.1-s ones
        assert up.stats["sent"] <= len(raw) // DEFAULT_MAX_CHUNK_BYTES + 2
        assert up.used == "ws"  # the server offers the WebSocket ingest: the gateway took it
    finally:
        srv.stop()


@pytest.mark.parametrize("transport", ["ws", "http"])
def test_kill9_mid_ingest_then_restart(tmp_path, transport):
    data = tmp_path / "data"
    tok = setup_data(data)
    # No checkpoint during the run: after the kill every chunk is re-analysed from the start,
    # so the fall is raised a second time and must be recognised as the same alert.
    srv = Server(data, "--checkpoint-every", "100000").start()
    raw = fall_bytes()
    rec = FakeRecorder(tmp_path / "rec", raw, 330, 0.04)
    up = Uploader(srv.url, tok["d1"], tmp_path / "spool", chunk_s=0.1, backoff_s=FAST, transport=transport)
    up.add_recording(rec.rec, live=True)
    rec.start()
    up.start()
    try:
        assert wait_for(lambda: fall_alerts(srv.url), 60), "no fall alert before the kill"
        assert up.used == transport
        acked_before = max(sp.ack_seq for sp in up.streams)
        srv.kill9()
        time.sleep(0.5)
        srv.start()
        rec.join()
        for sp in up.streams:
            sp.live = False
        assert wait_for(up.idle, 60), up.last_error
        up.stop()
        assert acked_before >= 0
        time.sleep(1.0)
        alerts = fall_alerts(srv.url)
        assert len(alerts) == 1, alerts
        assert server_bytes(data) == raw
    finally:
        srv.stop()


@pytest.mark.parametrize("transport", ["ws", "http"])
def test_disk_full_refuses_clearly_and_gateway_keeps_spooling(tmp_path, transport):
    data = tmp_path / "data"
    tok = setup_data(data)
    size = sum(p.stat().st_size for p in data.glob("kinetrack.db*"))
    limit = max(size, 256 * 1024) + 256 * 1024

    def fsize_limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    srv = Server(data, preexec=fsize_limit).start()
    raw = fall_bytes() * 60  # ~1.4 MB: more than the limit lets the server store
    rec = FakeRecorder(tmp_path / "rec", raw, 4096, 0.0)
    up = Uploader(
        srv.url,
        tok["d1"],
        tmp_path / "spool",
        chunk_s=0.1,
        max_chunk_bytes=32 * 1024,
        backoff_s=FAST,
        transport=transport,
    )
    up.add_recording(rec.rec, live=True)
    rec.start()
    up.start()
    try:
        assert wait_for(lambda: up.stats["refused"] > 0, 60), up.last_error
        assert "507" in (up.last_error or "") and "storage" in up.last_error.lower()
        assert up.used == transport
        acked = max(sp.ack_seq for sp in up.streams)
        sp = up.streams[0]
        acked_bytes = sp.acked_end
        assert 0 < acked_bytes < len(raw)
        # the server still answers (health) while refusing chunks
        assert httpx.get(f"{srv.url}/api/v1/health").status_code == 200
        srv.stop()
        # a new server without the limit: what was acknowledged is there, the rest arrives
        port = srv.port
        srv = Server(data)
        srv.port = port
        srv.start()
        rec.join()
        sp.live = False
        assert wait_for(up.idle, 60), up.last_error
        up.stop()
        assert acked >= 0
        assert server_bytes(data) == raw
    finally:
        srv.stop()
