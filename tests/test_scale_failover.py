"""Scale-out on real engines: ingest → NATS JetStream → two worker processes on one PostgreSQL.
Mid-stream one worker is killed with SIGKILL and nothing is restarted; the other takes its
patients over from their checkpoints. Every alert and every daily figure then equals a
single-process run of the same chunks: none lost, none doubled."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import time
import urllib.request
from datetime import datetime, timezone

import pytest

pytest.importorskip("nats", reason="nats-py not installed")
pytest.importorskip("psycopg", reason="psycopg not installed")

from kinetrack.serve.analysis import AnalysisPool
from kinetrack.serve.bus import InProcessBus
from kinetrack.serve.bus_nats import NatsBus
from kinetrack.serve.config import ServeConfig
from kinetrack.serve.ingest import Ingest
from kinetrack.serve.rawlog import RawLog
from kinetrack.serve.roles import open_shared_storage
from thesis_stream_oracle import oracle_encode, sent_packets

pytestmark = pytest.mark.slow  # two worker processes, ~3 patient-quarter-hours of analysis

PATIENTS = ("p1", "p2", "p3")
PROFILE = "thesis-nelson2005"
CHUNK_BYTES = 3300  # 150 packets of 22 bytes: five seconds of the thesis device
# Five minutes before midnight UTC: the streams cross a day boundary, so a day row is final.
START_UTC = datetime(2026, 3, 2, tzinfo=timezone.utc).timestamp() - 300.0


@pytest.fixture(scope="module")
def chunks() -> dict[str, list[bytes]]:
    out = {}
    for i, pid in enumerate(PATIENTS):
        ticks, data, _ = sent_packets("patient-day", i + 1, 1e9)
        raw = oracle_encode(ticks, data)
        out[pid] = [raw[k : k + CHUNK_BYTES] for k in range(0, len(raw), CHUNK_BYTES)]
    return out


def setup_patients(storage) -> None:
    for pid in PATIENTS:
        storage.create_patient(pid, f"patient {pid}", "UTC", "lower_back", PROFILE)
        storage.create_device(f"d-{pid}", pid, "lab", None)
        storage.upsert_stream(f"d-{pid}", "s1", pid, START_UTC, PROFILE, "lower_back")


def ingest(ing: Ingest, chunks: dict[str, list[bytes]], first: int, last: int) -> None:
    """Chunks first..last-1 of every patient, interleaved like concurrent gateways."""
    futures = []
    for seq in range(first, last):
        for pid in PATIENTS:
            if seq < len(chunks[pid]):
                data = chunks[pid][seq]
                offset = seq * CHUNK_BYTES
                futures.append(
                    ing.submit(f"d-{pid}", "s1", seq, offset, hashlib.sha256(data).hexdigest(), data, time.monotonic())
                )
    for f in futures:
        assert f.result(timeout=60)["status"] in ("stored", "duplicate")


def results(storage) -> tuple[list[tuple], dict]:
    alerts = sorted((a["patient_id"], a["rule"], a["event_time"]) for a in storage.list_alerts(None, limit=1000).items)
    days = {}
    for pid in PATIENTS:
        for d in storage.list_days(pid, None, None, None, 1000).items:
            days[(pid, d["day"])] = d["data"]
    return alerts, days


class NoEvents:
    def analysed(self, worker, out, new_alerts, status) -> None:
        pass


def single_process(tmp_path, url: str, chunks) -> tuple[list[tuple], dict]:
    cfg = ServeConfig(data_dir=tmp_path / "ref", database_url=url, checkpoint_every_s=1.0, analysis_workers=1)
    st = open_shared_storage(url)
    setup_patients(st)
    raw = RawLog(tmp_path / "ref" / "raw")
    bus = InProcessBus()
    pool = AnalysisPool(cfg, st, raw, NoEvents())
    bus.consume(pool.submit)
    ing = Ingest(st, raw, bus)
    ing.start()
    pool.start()
    ingest(ing, chunks, 0, max(map(len, chunks.values())))
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        done = [pool.status.get(pid, {}).get("analysed_seq") == len(chunks[pid]) - 1 for pid in PATIENTS]
        if all(done):
            break
        time.sleep(0.2)
    else:
        raise AssertionError(f"the single-process reference did not finish in 120 s: {pool.status}")
    pool.stop()
    ing.stop()
    out = results(st)
    st.engine.dispose()
    return out


def start_worker(tmp_path, name: str, db: str, nats_url: str) -> subprocess.Popen:
    p = subprocess.Popen(
        [sys.executable, "-m", "kinetrack.serve.roles", "worker", "--database", db, "--nats", nats_url,
         "--data-dir", str(tmp_path / name), "--worker-id", name, "--checkpoint-every-s", "1",
         "--threads", "1", "--lease-ttl-s", "2", "--start-margin-s", "0.5"],
        stdout=subprocess.PIPE, stderr=open(tmp_path / f"{name}.log", "wb"), text=True,
    )  # fmt: skip
    line = p.stdout.readline()
    assert line and json.loads(line)["ready"], (tmp_path / f"{name}.log").read_text()[-2000:]
    p.port = json.loads(line)["port"]  # type: ignore[attr-defined]
    return p


def test_kill9_worker_midstream_equals_single_process(tmp_path, chunks, postgres_server, nats_server):
    ref_alerts, ref_days = single_process(tmp_path, postgres_server.create_database(), chunks)
    assert any(r == "fall" for _, r, _ in ref_alerts) and ref_days, (ref_alerts, ref_days)

    db = postgres_server.create_database()
    st = open_shared_storage(db)
    setup_patients(st)
    workers = {name: start_worker(tmp_path, name, db, nats_server.url) for name in ("A", "B")}
    bus = NatsBus(nats_server.url, worker_id="ingest")
    ing = Ingest(st, RawLog(tmp_path / "ingest-raw"), bus)
    ing.start()
    n = max(map(len, chunks.values()))
    try:
        ingest(ing, chunks, 0, n // 2)
        # Let both workers own patients and the victim's analysis checkpoint mid-stream.
        # A stream analysed in one burst is checkpointed by the idle sweep (checkpoint_every_s = 1).
        deadline = time.monotonic() + 60
        victim = None
        while time.monotonic() < deadline:
            owners = bus.owners()
            if set(owners) == set(PATIENTS) and len(set(owners.values())) == 2:
                victim = owners["p1"]
                ck = st.load_checkpoint("d-p1", "s1")
                if ck is not None and ck["seq"] > 0:
                    break
            time.sleep(0.2)
        assert victim is not None and ck is not None, f"ownership never settled: {bus.owners()}"
        survivor = "B" if victim == "A" else "A"
        workers[victim].kill()  # SIGKILL: no lease given back, no final checkpoint
        workers[victim].wait(10)
        ingest(ing, chunks, n // 2, n)

        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            got_alerts, got_days = results(st)
            if got_alerts == ref_alerts and got_days == ref_days:
                break
            time.sleep(0.5)
        assert got_alerts == ref_alerts  # none lost, none doubled (each key once)
        assert got_days == ref_days  # every daily figure equal
        assert set(bus.owners().values()) == {survivor}
        with urllib.request.urlopen(f"http://127.0.0.1:{workers[survivor].port}/stats", timeout=10) as r:
            assert json.loads(r.read())["errors"] == 0
        log = (tmp_path / f"{survivor}.log").read_text().splitlines()
        owned = [json.loads(x) for x in log if '"event": "owned"' in x]
        assert owned and owned[-1]["patients"] == sorted(PATIENTS)
    finally:
        for p in workers.values():
            if p.poll() is None:
                p.terminate()
                p.wait(30)
        ing.stop()
        bus.close()
        st.engine.dispose()
