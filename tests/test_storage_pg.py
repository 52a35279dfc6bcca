"""The PostgreSQL storage backend with several processes on one real database (the scale-out
roles share it): migrations race safely, the audit hash chain stays one chain, and an alert's
idempotency key (patient, rule, event time) lets exactly one writer insert it."""

from __future__ import annotations

import multiprocessing as mp
import time

import pytest

pytest.importorskip("psycopg", reason="psycopg (PyPI psycopg[binary]) not installed")

from kinetrack.errors import KinetrackError
from kinetrack.serve.storage_pg import PgStorage, normalise_url, open_pg_storage

N_PROC = 3


def _alert(pid: str, event_time: float) -> dict:
    return {
        "patient_id": pid,
        "device_id": "d1",
        "rule": "fall",
        "severity": "urgent",
        "message": "possible fall",
        "event_time": event_time,
        "time_s": event_time - 1000.0,
        "raised_at": time.time(),
        "late": False,
        "state": "new",
        "data": "{}",
    }


def _worker(url: str, start_at: float, n: int, out) -> None:
    st = open_pg_storage(url)  # migrates (or finds it done) concurrently with the others
    while time.time() < start_at:
        time.sleep(0.001)
    new = []
    for i in range(n):
        st.append_audit("proc", "read", "p1", {"i": i})
        got = st.store_outputs(
            epochs=[], events=[], days=[], completeness=[], alerts=[_alert("p1", 2000.0 + i)], checkpoint=None
        )
        new += [a["event_time"] for a in got]
    out.put(new)
    st.engine.dispose()


def test_processes_share_one_database(postgres_url):
    from kinetrack.serve.storage import open_storage

    st = open_storage(postgres_url)  # the service's own entry point picks the PostgreSQL backend
    st.create_patient("p1", "P", "UTC", "lower_back", "thesis-nelson2005")
    st.create_device("d1", "p1", "lab", None)
    assert isinstance(st, PgStorage)
    st.engine.dispose()
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    n = 40
    start_at = time.time() + 3.0  # after every child has imported and opened the storage
    procs = [ctx.Process(target=_worker, args=(postgres_url, start_at, n, out)) for _ in range(N_PROC)]
    for p in procs:
        p.start()
    results = [out.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(60)
        assert p.exitcode == 0
    st = open_pg_storage(postgres_url)
    # One audit chain of every entry.
    assert st.verify_audit() == {"ok": True, "entries": N_PROC * n, "first_bad_id": None}
    # Each alert key inserted by exactly one of the racing writers, and stored once.
    won = sorted(t for r in results for t in r)
    assert won == [2000.0 + i for i in range(n)]
    page = st.list_alerts(["p1"], limit=1000)
    assert sorted(a["event_time"] for a in page.items) == won
    st.engine.dispose()


def test_bare_url_and_unreachable_server():
    assert normalise_url("postgresql://u@h/db") == "postgresql+psycopg://u@h/db"
    assert normalise_url("postgres://u@h/db") == "postgresql+psycopg://u@h/db"
    assert normalise_url("sqlite:///x.db") == "sqlite:///x.db"
    from engines import free_port

    with pytest.raises(KinetrackError, match="cannot open PostgreSQL"):
        open_pg_storage(f"postgresql://postgres@127.0.0.1:{free_port()}/x", connect_args={"connect_timeout": 2})


def test_storage_recovers_after_the_server_restarts(postgres_server):
    """Connections are not pinged before use: after a restart at most the first statement on a
    dead pooled connection fails (with a clear storage error), and the next ones reconnect."""
    import sqlalchemy.exc

    st = open_pg_storage(postgres_server.create_database())
    st.create_patient("p1", "P", "UTC", "lower_back", "thesis-nelson2005")
    assert st.get_patient("p1")["id"] == "p1"
    r = postgres_server._run(
        str(postgres_server.bindir / "pg_ctl"),
        "-D",
        str(postgres_server.data),
        "-l",
        str(postgres_server.dir / "log"),
        "-m",
        "fast",
        "-w",
        "restart",
    )
    assert r.returncode == 0, r.stderr
    failures = 0
    for _ in range(3):
        try:
            assert st.get_patient("p1")["id"] == "p1"
        except sqlalchemy.exc.DBAPIError as exc:
            assert exc.connection_invalidated  # recognised as a lost connection, the pool renews
            failures += 1
    assert failures <= 1
    assert st.get_patient("p1")["id"] == "p1"
    st.engine.dispose()
