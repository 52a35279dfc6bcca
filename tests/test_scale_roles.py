"""The three scale-out roles as `kinetrack serve --role ingest|worker|api` processes on a real
PostgreSQL and nats-server: a gateway uploads a fall to the ingest role, a worker analyses it,
the clinician's WebSocket on the api role receives the alert once, and every role answers its
health, readiness and Prometheus metrics endpoints."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import time

import httpx
import pytest

pytest.importorskip("nats", reason="nats-py not installed")
pytest.importorskip("psycopg", reason="psycopg not installed")
websockets = pytest.importorskip("websockets")

from serve_harness import CLIN_PW, auth, cut, fall_bytes, login, register, send

pytestmark = pytest.mark.slow  # three service processes


def setup_pg(url: str) -> str:
    from kinetrack.serve.auth import hash_password, new_token
    from kinetrack.serve.storage_pg import open_pg_storage

    st = open_pg_storage(url)
    st.create_user("dr_a", hash_password(CLIN_PW), "clinician", "dr_a")
    st.create_patient("p1", "Ann", "UTC", "lower_back", "thesis-nelson2005")
    st.assign("p1", "dr_a")
    token, h = new_token("ktd")
    st.create_device("d1", "p1", "", h)
    st.engine.dispose()
    return token


def serve(tmp_path, role: str, db: str, nats_url: str) -> tuple[subprocess.Popen, int]:
    from engines import free_port, wait_port

    port = free_port()
    log = open(tmp_path / f"{role}.log", "ab")
    p = subprocess.Popen(
        [sys.executable, "-m", "kinetrack", "serve", "--role", role, "--data", str(tmp_path / role),
         "--database", db, "--nats", nats_url, "--port", str(port), "--checkpoint-every", "1"],
        stdout=log, stderr=log,
    )  # fmt: skip
    assert wait_port(port, 60, p), (tmp_path / f"{role}.log").read_text()[-3000:]
    return p, port


def test_ingest_worker_api_processes(tmp_path, postgres_url, nats_server):
    token = setup_pg(postgres_url)
    procs = {}
    try:
        for role in ("worker", "ingest", "api"):
            procs[role] = serve(tmp_path, role, postgres_url, nats_server.url)
        base = {r: f"http://127.0.0.1:{p}" for r, (_, p) in procs.items()}
        for r in ("ingest", "api"):
            assert httpx.get(f"{base[r]}/api/v1/health").json()["status"] == "ok"
        for r in base:
            ready = "/readyz"
            deadline = time.monotonic() + 20
            while httpx.get(base[r] + ready).status_code != 200 and time.monotonic() < deadline:
                time.sleep(0.2)
            assert httpx.get(base[r] + ready).json() == {"ready": True}

        tok = login(base["api"], "dr_a", CLIN_PW)

        async def run() -> list[dict]:
            ws_url = base["api"].replace("http", "ws") + f"/api/v1/ws?token={tok}"
            got = []
            async with websockets.connect(ws_url) as ws:
                await ws.send(json.dumps({"type": "subscribe", "topics": ["alerts"]}))
                with httpx.Client(base_url=base["ingest"], timeout=30) as c:
                    register(c, "d1", "s1", token, start_utc="2026-01-02T03:04:05Z")
                    for i, (o, b) in enumerate(cut(fall_bytes(), 660)):
                        r = send(c, "d1", "s1", i, o, b, token)
                        assert r.status_code == 200 and r.json()["status"] == "stored", r.text
                deadline = time.monotonic() + 60
                while time.monotonic() < deadline:
                    try:
                        m = json.loads(await asyncio.wait_for(ws.recv(), timeout=1.0))
                    except asyncio.TimeoutError:
                        if any(a["alert"]["rule"] == "fall" for a in got):
                            break
                        continue
                    if m.get("type") == "alert":
                        got.append(m)
            return got

        pushed = asyncio.run(run())
        falls = [m for m in pushed if m["alert"]["rule"] == "fall"]
        assert len(falls) == 1 and falls[0]["event"] == "new"
        assert falls[0]["alert"]["event_time"].startswith("2026-01-02T03:04:2")
        listed = httpx.get(f"{base['api']}/api/v1/patients/p1/alerts", headers=auth(tok)).json()["items"]
        assert [a["id"] for a in listed if a["rule"] == "fall"] == [falls[0]["alert"]["id"]]

        m_ing = httpx.get(f"{base['ingest']}/metrics").text
        n_chunks = len(cut(fall_bytes(), 660))
        assert f"kinetrack_chunks_ingested_total {float(n_chunks)}" in m_ing
        m_w = httpx.get(f"{base['worker']}/metrics").text
        assert 'kinetrack_alerts_raised_total{rule="fall"} 1.0' in m_w
        assert "kinetrack_worker_patients{" in m_w and 'kinetrack_patient_lag_chunks{patient="p1"} 0.0' in m_w
        # Reads were audited by two processes (ingest, api) into one chain.
        from kinetrack.serve.storage_pg import open_pg_storage

        st = open_pg_storage(postgres_url)
        chain = st.verify_audit()
        st.engine.dispose()
        assert chain["ok"] and chain["entries"] > 0, chain
    finally:
        for p, _ in procs.values():
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(30)
                except subprocess.TimeoutExpired:
                    p.kill()
