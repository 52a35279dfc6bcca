"""Chunk ingest against a real `kinetrack serve` (uvicorn subprocess, SQLite in a temp dir):
idempotent repeats, out-of-order chunks and gaps, and the 4xx answers to malformed, oversized,
replayed and wrongly-signed chunks and to the wrong device token."""

from __future__ import annotations

import hashlib
import time

import pytest

from serve_harness import (
    CLIN_PW,
    api_client,
    auth,
    chunk_request,
    cut,
    fall_bytes,
    login,
    register,
    send,
    served,
    wait_for,
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with served(tmp_path_factory.mktemp("ingest") / "data") as s:
        yield s


@pytest.fixture()
def client(server):
    with api_client(server) as c:
        yield c


def test_repeated_chunk_is_ignored_and_out_of_order_is_accepted_with_gap(server, client):
    _, tok = server
    register(client, "d1", "order", tok["d1"])
    parts = cut(bytes(range(256)) * 40, 1000)
    r = send(client, "d1", "order", 0, parts[0][0], parts[0][1], tok["d1"]).json()
    assert (r["status"], r["ack_seq"]) == ("stored", 0)
    r = send(client, "d1", "order", 0, parts[0][0], parts[0][1], tok["d1"]).json()
    assert (r["status"], r["ack_seq"]) == ("duplicate", 0)
    r = send(client, "d1", "order", 3, parts[3][0], parts[3][1], tok["d1"]).json()
    assert r["status"] == "stored" and r["ack_seq"] == 0 and r["gaps"] == [[1, 2]]
    r = send(client, "d1", "order", 2, parts[2][0], parts[2][1], tok["d1"]).json()
    assert r["ack_seq"] == 0 and r["gaps"] == [[1, 1]]
    r = send(client, "d1", "order", 1, parts[1][0], parts[1][1], tok["d1"]).json()
    assert r["ack_seq"] == 3 and r["gaps"] == []
    st = client.get("/api/v1/devices/d1/streams/order", headers=auth(tok["d1"])).json()
    assert st["ack_seq"] == 3 and st["next_offset"] == sum(len(p[1]) for p in parts[:4])
    # The same seq with other bytes is a conflict, not a silent overwrite.
    r = send(client, "d1", "order", 1, parts[1][0], b"x" * len(parts[1][1]), tok["d1"])
    assert r.status_code == 409 and r.json()["code"] == "chunk-conflict"
    # An offset that does not continue the previous chunk.
    r = send(client, "d1", "order", 4, parts[4][0] + 1, parts[4][1], tok["d1"])
    assert r.status_code == 409 and r.json()["code"] == "offset-conflict"
    assert r.headers["content-type"].startswith("application/problem+json")


def test_bad_chunks_answer_clear_4xx(server, client):
    _, tok = server
    register(client, "d1", "bad", tok["d1"])
    data = b"\x01" * 100
    path, h = chunk_request("d1", "bad", 0, 0, data, tok["d1"])
    # malformed headers
    for name, value in (("X-Kinetrack-Offset", "abc"), ("X-Kinetrack-SHA256", "zz"), ("X-Kinetrack-Sent-At", "now")):
        r = client.post(path, content=data, headers={**h, name: value})
        assert r.status_code == 400, (name, r.text)
        assert r.json()["status"] == 400
    # body does not match its SHA-256 (signature is over the declared hash, so it verifies)
    r = client.post(path, content=b"\x02" * 100, headers=h)
    assert r.status_code == 422 and r.json()["code"] == "sha256-mismatch"
    # wrongly signed
    r = client.post(path, content=data, headers={**h, "X-Kinetrack-Signature": "0" * 64})
    assert r.status_code == 401 and r.json()["code"] == "bad-signature"
    # replayed: a request signed long ago
    path2, h2 = chunk_request("d1", "bad", 0, 0, data, tok["d1"], sent_at=time.time() - 3600)
    r = client.post(path2, content=data, headers=h2)
    assert r.status_code == 401 and "replayed" in r.json()["detail"]
    # oversized (limit 1 MiB)
    big = b"\x00" * ((1 << 20) + 1)
    path3, h3 = chunk_request("d1", "bad", 0, 0, big, tok["d1"])
    r = client.post(path3, content=big, headers=h3)
    assert r.status_code == 413 and r.json()["code"] == "chunk-too-large"
    # unregistered stream
    path4, h4 = chunk_request("d1", "nostream", 0, 0, data, tok["d1"])
    assert client.post(path4, content=data, headers=h4).status_code == 404
    # nothing of the above was stored; a good chunk still is
    r = client.post(path, content=data, headers=chunk_request("d1", "bad", 0, 0, data, tok["d1"])[1])
    assert r.status_code == 200 and r.json()["ack_seq"] == 0


def test_device_tokens(server, client):
    srv, tok = server
    register(client, "d1", "tok", tok["d1"])
    # another patient's device token → 403, on every ingest endpoint
    assert client.put("/api/v1/devices/d1/streams/tok", json={}, headers=auth(tok["d2"])).status_code == 403
    assert client.get("/api/v1/devices/d1/streams/tok", headers=auth(tok["d2"])).status_code == 403
    assert client.post("/api/v1/devices/d1/heartbeat", json={}, headers=auth(tok["d2"])).status_code == 403
    path, h = chunk_request("d1", "tok", 0, 0, b"abc", tok["d2"])
    assert client.post(path, content=b"abc", headers=h).status_code == 403
    # no token / a made-up token → 401
    assert client.get("/api/v1/devices/d1/streams/tok").status_code == 401
    assert client.get("/api/v1/devices/d1/streams/tok", headers=auth("ktd_nonsense")).status_code == 401
    # a user token is not a device token
    user = login(srv.url, "dr_a", CLIN_PW)
    assert client.get("/api/v1/devices/d1/streams/tok", headers=auth(user)).status_code == 401
    me = client.get("/api/v1/devices/self", headers=auth(tok["d1"])).json()
    assert (me["device_id"], me["patient_id"]) == ("d1", "p1")


def test_revoked_device_token_is_refused(server, client, tmp_path):
    srv, tok = server
    admin = login(srv.url, "admin", "admin-password-1")
    r = client.post("/api/v1/patients/p1/devices", json={"id": "d-rev"}, headers=auth(admin))
    assert r.status_code == 201
    t = r.json()["token"]
    assert client.get("/api/v1/devices/self", headers=auth(t)).status_code == 200
    assert client.delete("/api/v1/devices/d-rev/token", headers=auth(admin)).status_code == 204
    assert client.get("/api/v1/devices/self", headers=auth(t)).status_code == 401
    # tokens are stored hashed: neither the database nor its WAL contains the token text
    db = b"".join(p.read_bytes() for p in srv.data.glob("kinetrack.db*"))
    assert t.encode() not in db and hashlib.sha256(t.encode()).hexdigest().encode() in db


def test_fall_alert_is_stored_once_with_true_event_time(server, client):
    srv, tok = server
    start = "2026-01-02T03:04:05Z"
    register(client, "d1", "fall", tok["d1"], start_utc=start)
    raw = fall_bytes()
    for i, (o, b) in enumerate(cut(raw, 660)):
        assert send(client, "d1", "fall", i, o, b, tok["d1"]).status_code == 200
    for i, (o, b) in enumerate(cut(raw, 660)[:5]):  # repeats change nothing
        assert send(client, "d1", "fall", i, o, b, tok["d1"]).json()["status"] == "duplicate"
    t = login(srv.url, "dr_a", CLIN_PW)
    items = wait_for(
        lambda: [
            a
            for a in client.get("/api/v1/patients/p1/alerts", headers=auth(t)).json()["items"]
            if a["rule"] == "fall" and a["event_time"].startswith("2026-01-02")
        ]
    )
    assert len(items) == 1
    a = items[0]
    # simulator truth: the fall scenario's impact ≈ 15 s after device time 0
    assert a["event_time"].startswith("2026-01-02T03:04:2")
    assert a["late"] is True  # its event time (Jan 2) is long before it was raised
    assert a["severity"] == "urgent" and a["state"] == "new"
