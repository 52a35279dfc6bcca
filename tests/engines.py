"""Real engines for tests: a throwaway PostgreSQL cluster and a throwaway `nats-server -js`, each
started in a temporary directory on a free 127.0.0.1 port and removed afterwards. No mocks: the
storage and bus tests talk to the real servers. Where a program is missing (see
scripts/install-engines.sh) the fixtures skip, naming what is missing.

PostgreSQL refuses to run as root, so as root the cluster is initialised and run as an
unprivileged user (`ktpg`, created when absent) through `runuser`."""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
import time
import uuid
from pathlib import Path

import pytest

PG_USER = "ktpg"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_port(port: int, timeout_s: float, proc: subprocess.Popen | None = None) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            return False
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return True
        except OSError:
            time.sleep(0.05)
    return False


def pg_bindir() -> Path | None:
    """The newest /usr/lib/postgresql/N/bin holding initdb and pg_ctl, else initdb on PATH."""
    cands = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"), key=lambda p: int(Path(p).parts[4]))
    if cands:
        return Path(cands[-1]).parent
    found = shutil.which("initdb")
    return Path(found).parent if found else None


class PostgresServer:
    """One PostgreSQL cluster in a temp dir; `url(dbname)` gives a SQLAlchemy URL (psycopg 3)."""

    def __init__(self) -> None:
        self.bindir = pg_bindir()
        if self.bindir is None:
            raise RuntimeError("PostgreSQL not installed (initdb/pg_ctl; Debian package `postgresql`)")
        self.port = free_port()
        self._as_user: list[str] = []
        base = None
        if os.geteuid() == 0:
            try:
                pwd.getpwnam(PG_USER)
            except KeyError:
                subprocess.run(["useradd", "-M", "-r", "-s", "/usr/sbin/nologin", PG_USER], check=True)
            self._as_user = ["runuser", "-u", PG_USER, "--"]
            base = "/tmp"
        self.dir = Path(tempfile.mkdtemp(prefix="kt-pg-", dir=base))
        if self._as_user:
            shutil.chown(self.dir, PG_USER, PG_USER)
        self.data = self.dir / "data"

    def _run(self, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run([*self._as_user, *args], capture_output=True, text=True, timeout=120)

    def start(self) -> PostgresServer:
        r = self._run(
            str(self.bindir / "initdb"),
            "-D",
            str(self.data),
            "-U",
            "postgres",
            "-A",
            "trust",
            "-E",
            "UTF8",
            "--no-sync",
        )
        if r.returncode:
            raise RuntimeError(f"initdb failed: {r.stderr.strip()[-400:]}")
        opts = f"-p {self.port} -c listen_addresses=127.0.0.1 -k {self.dir} -c fsync=off -c max_connections=200"
        r = self._run(
            str(self.bindir / "pg_ctl"), "-D", str(self.data), "-l", str(self.dir / "log"), "-o", opts, "-w", "start"
        )
        if r.returncode or not wait_port(self.port, 20):
            log = (self.dir / "log").read_text() if (self.dir / "log").exists() else r.stderr
            raise RuntimeError(f"pg_ctl start failed: {log.strip()[-400:]}")
        return self

    def url(self, dbname: str = "postgres") -> str:
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/{dbname}"

    def create_database(self) -> str:
        """A fresh, empty database; returns its URL."""
        import psycopg

        name = "kt_" + uuid.uuid4().hex[:12]
        with psycopg.connect(f"host=127.0.0.1 port={self.port} user=postgres dbname=postgres", autocommit=True) as c:
            c.execute(f'CREATE DATABASE "{name}"')
        return self.url(name)

    def stop(self) -> None:
        self._run(str(self.bindir / "pg_ctl"), "-D", str(self.data), "-m", "immediate", "stop")
        shutil.rmtree(self.dir, ignore_errors=True)


class NatsServer:
    """One `nats-server -js` on a free port with its store in a temp dir. `kill()` / `start()`
    again keep the store, so a test can restart the server over the same stream."""

    def __init__(self) -> None:
        self.exe = shutil.which("nats-server") or (
            "/usr/sbin/nats-server" if Path("/usr/sbin/nats-server").exists() else None
        )
        if self.exe is None:
            raise RuntimeError("nats-server not installed (Debian package `nats-server`)")
        self.port = free_port()
        self.dir = Path(tempfile.mkdtemp(prefix="kt-nats-"))
        self.proc: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"nats://127.0.0.1:{self.port}"

    def start(self) -> NatsServer:
        log = open(self.dir / "log", "ab")
        self.proc = subprocess.Popen(
            [self.exe, "-js", "-a", "127.0.0.1", "-p", str(self.port), "-sd", str(self.dir / "store")],
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        log.close()
        if not wait_port(self.port, 15, self.proc) or not self._jetstream_ready(10):
            self.kill()
            raise RuntimeError(f"nats-server did not start: {(self.dir / 'log').read_text()[-400:]}")
        return self

    def _jetstream_ready(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=1) as s:
                    if b'"jetstream":true' in s.recv(4096):
                        return True
            except OSError:
                pass
            time.sleep(0.05)
        return False

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        self.proc = None

    def stop(self) -> None:
        self.kill()
        shutil.rmtree(self.dir, ignore_errors=True)


@pytest.fixture(scope="session")
def postgres_server():
    """A PostgreSQL cluster for the whole session (skips naming what is missing)."""
    try:
        pytest.importorskip("psycopg", reason="psycopg (PyPI `psycopg[binary]`) not installed")
        server = PostgresServer().start()
    except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
        pytest.skip(f"PostgreSQL unavailable: {exc} (run scripts/install-engines.sh)")
    yield server
    server.stop()


@pytest.fixture
def postgres_url(postgres_server) -> str:
    """A fresh empty database on the session's cluster."""
    return postgres_server.create_database()


@pytest.fixture
def nats_server():
    """A fresh `nats-server -js` per test (its own store)."""
    try:
        server = NatsServer().start()
    except (RuntimeError, OSError) as exc:
        pytest.skip(f"NATS unavailable: {exc} (run scripts/install-engines.sh)")
    yield server
    server.stop()


@pytest.fixture
def nats_url(nats_server) -> str:
    return nats_server.url
