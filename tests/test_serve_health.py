"""Device health and the alert clock on a real server with short limits: no data → one
`no_data` alert per silence, a gap that stays open → `link_loss`, completeness per day from the
samples received, snooze holds escalation, the admin CLI and TLS."""

from __future__ import annotations

import json
import shutil
import ssl
import subprocess
import time

import httpx
import pytest

from serve_harness import (
    ADMIN_PW,
    CLIN_PW,
    Server,
    auth,
    cut,
    fall_bytes,
    kt,
    login,
    register,
    send,
    setup_data,
    wait_for,
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    data = tmp_path_factory.mktemp("health") / "data"
    tok = setup_data(data)
    srv = Server(
        data, "--no-data-after", "1.5", "--link-loss-after", "1", "--check-every", "0.3", "--escalate-after", "1.5"
    ).start()
    yield srv, tok
    srv.stop()


def _alerts(srv, rule: str, pid: str = "p1") -> list[dict]:
    t = login(srv.url, "admin", ADMIN_PW)
    items = httpx.get(f"{srv.url}/api/v1/patients/{pid}/alerts", headers=auth(t), params={"limit": 1000}).json()[
        "items"
    ]
    return [a for a in items if a["rule"] == rule]


def test_no_data_link_loss_completeness_and_snooze(env):
    srv, tok = env
    raw = fall_bytes()
    parts = cut(raw, 660)
    with httpx.Client(base_url=srv.url) as c:
        register(c, "d1", "h", tok["d1"], start_utc="2026-12-24T10:00:00Z")
        for i, (o, b) in enumerate(parts):
            assert send(c, "d1", "h", i, o, b, tok["d1"]).status_code == 200
        # p2's device leaves a gap (chunk 1 never comes)
        register(c, "d2", "g", tok["d2"])
        assert send(c, "d2", "g", 0, 0, parts[0][1], tok["d2"]).status_code == 200
        r = send(c, "d2", "g", 2, parts[2][0], parts[2][1], tok["d2"]).json()
        assert r["gaps"] == [[1, 1]]
    # silence: one no_data alert (dated at the last chunk), not one per check
    assert wait_for(lambda: _alerts(srv, "no_data"), 20)
    time.sleep(1.5)
    assert len(_alerts(srv, "no_data")) == 1
    loss = wait_for(lambda: _alerts(srv, "link_loss", "p2"), 20)
    assert loss and loss[0]["data"]["from_seq"] == 1 and loss[0]["data"]["to_seq"] == 1
    # completeness: the seconds of samples received on the stream's local day
    a = login(srv.url, "dr_a", CLIN_PW)
    comp = wait_for(
        lambda: httpx.get(f"{srv.url}/api/v1/patients/p1/completeness", headers=auth(a)).json()["items"], 20
    )
    assert comp[0]["day"] == "2026-12-24"
    duration = 35.2  # the fall scenario's length (simulator)
    assert 0.8 * duration < comp[0]["received_s"] <= 1.05 * duration
    # snooze: an urgent alert snoozed right away is not escalated while snoozed
    fall = wait_for(lambda: _alerts(srv, "fall"), 20)[0]
    if fall["escalated_at"] is None:
        r = httpx.post(
            f"{srv.url}/api/v1/alerts/{fall['id']}/snooze", json={"minutes": 10, "note": "later"}, headers=auth(a)
        )
        assert r.status_code == 200 and r.json()["snoozed_until"] is not None
        time.sleep(2.5)
        assert _alerts(srv, "fall")[0]["escalated_at"] is None


def test_admin_cli(tmp_path):
    data = tmp_path / "d"
    pw = tmp_path / "pw"
    pw.write_text("a-long-password")
    assert kt("admin", "init", "--data", str(data), "--password-file", str(pw)).returncode == 0
    r = kt("admin", "init", "--data", str(data), "--password-file", str(pw))
    assert r.returncode == 2 and "already has users" in r.stderr
    assert kt("admin", "user", "add", "--data", str(data), "dr_x", "--password-file", str(pw)).returncode == 0
    r = kt("admin", "patient", "add", "--data", str(data), "--id", "px", "--name", "X", "--clinician", "dr_x")
    assert r.returncode == 0 and r.stdout.strip() == "px"
    r = kt("admin", "patient", "add", "--data", str(data), "--id", "bad id", "--name", "X")
    assert r.returncode == 2 and "patient id" in r.stderr
    r = kt("admin", "device", "add", "--data", str(data), "--patient", "px", "--id", "dx")
    token = json.loads(r.stdout)["token"]
    assert token.startswith("ktd_") and token not in (data / "kinetrack.db").read_bytes().decode("latin-1")
    assert kt("admin", "device", "revoke", "--data", str(data), "dx").returncode == 0
    r = kt("admin", "audit", "verify", "--data", str(data))
    assert r.returncode == 0 and json.loads(r.stdout)["ok"] is True


def test_tls(tmp_path):
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed (needed to make a test certificate)")
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(
        [
            "openssl",
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-keyout",
            str(key),
            "-out",
            str(cert),
            "-days",
            "1",
            "-subj",
            "/CN=127.0.0.1",
            "-addext",
            "subjectAltName=IP:127.0.0.1",
        ],
        check=True,
        capture_output=True,
    )
    data = tmp_path / "data"
    setup_data(data)
    srv = Server(data, "--tls-cert", str(cert), "--tls-key", str(key)).start()
    try:
        r = httpx.get(
            f"https://127.0.0.1:{srv.port}/api/v1/health", verify=ssl.create_default_context(cafile=str(cert))
        )
        assert r.status_code == 200 and r.json()["status"] == "ok"
        with pytest.raises(httpx.HTTPError):
            httpx.get(f"http://127.0.0.1:{srv.port}/api/v1/health", timeout=5)
    finally:
        srv.stop()
    r = kt("serve", "--data", str(data), "--tls-cert", str(cert))
    assert r.returncode == 2 and "both --tls-cert and --tls-key" in r.stderr
