"""The service's own server tests, unchanged, against PostgreSQL: the test functions of
test_serve_ingest.py and test_serve_access.py run here a second time with their `server` /
`env` fixtures backed by `kinetrack serve --database postgresql://…` on a real PostgreSQL
(tests/engines.py) instead of SQLite. Only test_revoked_device_token_is_refused is left out: it
reads SQLite's database files to show the token is stored hashed."""

from __future__ import annotations

import threading
from http.server import HTTPServer

import pytest

pytest.importorskip("psycopg", reason="psycopg (PyPI psycopg[binary]) not installed")

import serve_harness
import test_serve_access as access
import test_serve_ingest as ingest

pytestmark = pytest.mark.slow


def setup_data_pg(data, url: str) -> dict:
    """serve_harness.setup_data (the same users, patients and devices) written to PostgreSQL."""
    import kinetrack.serve.storage as storage_pkg
    from kinetrack.serve.storage_pg import open_pg_storage

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(storage_pkg, "open_storage", lambda _url, **kw: open_pg_storage(url, **kw))
        return serve_harness.setup_data(data)


@pytest.fixture(scope="module")
def server(tmp_path_factory, postgres_server):
    url = postgres_server.create_database()
    data = tmp_path_factory.mktemp("pg-ingest") / "data"
    with serve_harness.served(data, "--database", url, setup=lambda d: setup_data_pg(d, url)) as s:
        yield s


@pytest.fixture()
def client(server):
    with serve_harness.api_client(server) as c:
        yield c


@pytest.fixture(scope="module")
def env(tmp_path_factory, postgres_server):
    url = postgres_server.create_database()
    tmp = tmp_path_factory.mktemp("pg-access")
    data = tmp / "data"
    tok = setup_data_pg(data, url)
    access.Hook.calls.clear()  # the receiver's state is class-level: start as their module does
    access.Hook.fail_first[0] = True
    hook = HTTPServer(("127.0.0.1", 0), access.Hook)
    threading.Thread(target=hook.serve_forever, daemon=True).start()
    srv = serve_harness.Server(data, "--database", url, "--escalate-after", "1", "--check-every", "0.3").start()
    users = {
        u: serve_harness.login(srv.url, u, serve_harness.ADMIN_PW if u == "admin" else serve_harness.CLIN_PW)
        for u in ("admin", "dr_a", "dr_b", "viewer_a")
    }
    yield {"srv": srv, "tok": tok, "users": users, "hook": hook, "tmp": tmp}
    srv.stop()
    hook.shutdown()


SQLITE_ONLY = {"test_revoked_device_token_is_refused"}
for _mod in (ingest, access):
    for _name in dir(_mod):
        if _name.startswith("test_") and _name not in SQLITE_ONLY and callable(getattr(_mod, _name)):
            globals()[_name] = getattr(_mod, _name)
