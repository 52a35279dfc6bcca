"""Test helpers for the service: a real `kinetrack serve` subprocess on a free 127.0.0.1 port
with a fresh data directory, an admin, a clinician, a patient and a device; and a signed chunk
uploader (the gateway's wire protocol, independent of source/uploader.py)."""

from __future__ import annotations

import contextlib
import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx

from kinetrack.serve.auth import sign_chunk

ADMIN_PW = "admin-password-1"
CLIN_PW = "clinician-password-1"


def kt(*args: str, input: str | None = None, env=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "kinetrack", *args], capture_output=True, text=True, input=input, env=env, check=False
    )


def setup_data(data: Path) -> dict:
    """Admin, clinicians dr_a and dr_b, viewer_a; patients p1 (dr_a, viewer_a), p2 (dr_b) with
    hostile names; devices d1 (p1), d2 (p2). Written through Storage (the admin CLI has its own
    test); returns the device tokens."""
    from kinetrack.serve.auth import hash_password, new_token
    from kinetrack.serve.config import ServeConfig
    from kinetrack.serve.storage import open_storage

    data.mkdir(parents=True, exist_ok=True)
    st = open_storage(ServeConfig(data).db_url)
    st.create_user("admin", hash_password(ADMIN_PW), "admin", "Admin")
    clin = hash_password(CLIN_PW)
    for name, role in (("dr_a", "clinician"), ("dr_b", "clinician"), ("viewer_a", "viewer")):
        st.create_user(name, clin, role, name)
    st.create_patient("p1", "Ann <b>Example</b>", "UTC", "lower_back", "thesis-nelson2005")
    st.create_patient("p2", "Bob'); DROP TABLE patients;--", "Europe/Berlin", "lower_back", "thesis-nelson2005")
    for pid, u in (("p1", "dr_a"), ("p1", "viewer_a"), ("p2", "dr_b")):
        st.assign(pid, u)
    out = {}
    for did, pid in (("d1", "p1"), ("d2", "p2")):
        token, h = new_token("ktd")
        st.create_device(did, pid, "", h)
        out[did] = token
    st.engine.dispose()
    return out


class Server:
    def __init__(self, data: Path, *extra: str, preexec=None) -> None:
        self.data = data
        self.extra = extra
        self.preexec = preexec
        self.proc: subprocess.Popen | None = None
        self.port: int | None = None

    def start(self, timeout_s: float = 30.0) -> Server:
        pf = self.data.parent / f"{self.data.name}.port"
        pf.unlink(missing_ok=True)
        log = open(self.data.parent / f"{self.data.name}.log", "ab")
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "kinetrack",
                "serve",
                "--data",
                str(self.data),
                "--port",
                str(self.port or 0),
                "--port-file",
                str(pf),
                *self.extra,
            ],
            stdout=log,
            stderr=log,
            preexec_fn=self.preexec,
        )
        deadline = time.monotonic() + timeout_s
        while not pf.exists():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(
                    f"server did not start: {(self.data.parent / f'{self.data.name}.log').read_text()[-2000:]}"
                )
            time.sleep(0.05)
        self.port = int(pf.read_text())
        return self

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def kill9(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def log(self) -> str:
        return (self.data.parent / f"{self.data.name}.log").read_text(errors="replace")


def login(base: str, user: str, pw: str) -> str:
    r = httpx.post(f"{base}/api/v1/auth/login", json={"username": user, "password": pw})
    assert r.status_code == 200, r.text
    return r.json()["token"]


def auth(token: str) -> dict:
    return {"Authorization": f"Bearer {token}"}


def register(client: httpx.Client, did: str, stream: str, token: str, start_utc: str | None = None) -> dict:
    r = client.put(f"/api/v1/devices/{did}/streams/{stream}", json={"start_utc": start_utc}, headers=auth(token))
    assert r.status_code == 200, r.text
    return r.json()


def chunk_request(did: str, stream: str, seq: int, offset: int, data: bytes, token: str, sent_at: float | None = None):
    sha = hashlib.sha256(data).hexdigest()
    sent = f"{time.time() if sent_at is None else sent_at:.3f}"
    headers = {
        **auth(token),
        "Content-Type": "application/octet-stream",
        "X-Kinetrack-Offset": str(offset),
        "X-Kinetrack-SHA256": sha,
        "X-Kinetrack-Sent-At": sent,
        "X-Kinetrack-Signature": sign_chunk(token, did, stream, seq, offset, sha, sent),
    }
    return f"/api/v1/devices/{did}/streams/{stream}/chunks/{seq}", headers


def send(
    client: httpx.Client, did: str, stream: str, seq: int, offset: int, data: bytes, token: str, **kw
) -> httpx.Response:
    path, headers = chunk_request(did, stream, seq, offset, data, token, **kw)
    return client.post(path, content=data, headers=headers)


def cut(raw: bytes, size: int) -> list[tuple[int, bytes]]:
    return [(o, raw[o : o + size]) for o in range(0, len(raw), size)]


def fall_bytes(seed: int = 0) -> bytes:
    from kinetrack.source.emulator import simulate_emission

    em, _ = simulate_emission("fall", "thesis-nelson2005", seed, None)
    return em.encode()


def wait_for(fn, timeout_s: float = 20.0, every_s: float = 0.1):
    deadline = time.monotonic() + timeout_s
    while True:
        v = fn()
        if v:
            return v
        if time.monotonic() > deadline:
            return v
        time.sleep(every_s)


os.environ.setdefault("KINETRACK_SERVE_TEST", "1")


@contextlib.contextmanager
def served(data: Path, *server_args: str, setup=None):
    """A running server on freshly set-up data (`setup`, default `setup_data`): yields
    (server, tokens) and stops the server afterwards."""
    tokens = (setup or setup_data)(data)
    srv = Server(data, *server_args).start()
    try:
        yield srv, tokens
    finally:
        srv.stop()


@contextlib.contextmanager
def api_client(server):
    """An HTTP client on a `served` server's base URL."""
    with httpx.Client(base_url=server[0].url, timeout=30) as c:
        yield c
