"""The service's device-health test, unchanged, against PostgreSQL: the test function of
test_serve_health.py (no data, link loss, completeness per local day, snooze and escalation)
runs a second time with its `env` fixture backed by `kinetrack serve --database postgresql://…`
on a real PostgreSQL (tests/engines.py). The admin-CLI and TLS tests there do not touch the
storage backend and are not repeated."""

from __future__ import annotations

import pytest

pytest.importorskip("psycopg", reason="psycopg (PyPI psycopg[binary]) not installed")

import serve_harness
import test_serve_health as health
from test_storage_pg_serve import setup_data_pg

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def env(tmp_path_factory, postgres_server):
    url = postgres_server.create_database()
    data = tmp_path_factory.mktemp("pg-health") / "data"
    tok = setup_data_pg(data, url)
    srv = serve_harness.Server(
        data,
        "--database",
        url,
        "--no-data-after",
        "1.5",
        "--link-loss-after",
        "1",
        "--check-every",
        "0.3",
        "--escalate-after",
        "1.5",
    ).start()
    yield srv, tok
    srv.stop()


test_no_data_link_loss_completeness_and_snooze = health.test_no_data_link_loss_completeness_and_snooze
