"""The analysis pool's own tests, unchanged, against PostgreSQL: the test functions of
test_serve_rules.py (a user rule raising a live alert through ingest and the pool) and
test_serve_lanes.py (backlog and live lanes, watched streams first) run here a second time,
with every SQLite URL they open — `Service` through `ServeConfig.db_url`, the lanes' own
`open_storage` — answered by a fresh database on a real PostgreSQL server (tests/engines.py)."""

from __future__ import annotations

import pytest

pytest.importorskip("psycopg", reason="psycopg (PyPI psycopg[binary]) not installed")

import kinetrack.serve.service as service_mod
import test_serve_lanes as lanes
import test_serve_rules as rules
from kinetrack.serve.storage_pg import open_pg_storage

raw = lanes.raw  # the lanes' module-scoped stream fixture

pytestmark = pytest.mark.slow


@pytest.fixture(autouse=True)
def storage_on_postgres(postgres_server, monkeypatch):
    """Each SQLite URL a test opens becomes one fresh PostgreSQL database (the same one each
    time that URL is opened again within the test)."""
    dbs: dict[str, str] = {}
    opened = []

    def open_storage(url: str, **kw):
        assert url.startswith("sqlite"), url
        if url not in dbs:
            dbs[url] = postgres_server.create_database()
        st = open_pg_storage(dbs[url], **kw)
        opened.append(st)
        return st

    monkeypatch.setattr(service_mod, "open_storage", open_storage)
    monkeypatch.setattr(lanes, "open_storage", open_storage)
    yield dbs
    assert dbs, "the test opened no storage: it did not run on PostgreSQL"
    for st in opened:
        st.engine.dispose()


NO_STORAGE = {"test_bad_rule_specs_are_refused_by_name"}  # pure: nothing to run on PostgreSQL
for _mod in (rules, lanes):
    for _name in dir(_mod):
        if _name.startswith("test_") and _name not in NO_STORAGE and callable(getattr(_mod, _name)):
            globals()[_name] = getattr(_mod, _name)
