"""Access control, alert lifecycle, WebSocket push, webhooks and escalation against a real
server: every endpoint without credentials → 401, another clinician's patient → 404 like a
missing one, roles, rate-limited login, injection in names, the audit chain."""

from __future__ import annotations

import asyncio
import hashlib
import hmac
import json
import threading
from http.server import BaseHTTPRequestHandler, HTTPServer

import httpx
import pytest
import websockets
from websockets.exceptions import ConnectionClosed

from kinetrack.serve.app import create_app
from kinetrack.serve.config import ServeConfig
from serve_harness import ADMIN_PW, CLIN_PW, Server, auth, cut, fall_bytes, login, register, send, setup_data, wait_for

pytestmark = pytest.mark.slow


class Hook(BaseHTTPRequestHandler):
    """A webhook receiver that fails its first call (to see the retry) and records the rest."""

    calls: list = []
    fail_first = [True]

    def do_POST(self):  # noqa: N802 - http.server's name
        body = self.rfile.read(int(self.headers["Content-Length"]))
        Hook.calls.append((dict(self.headers), body))
        code = 500 if Hook.fail_first[0] else 200
        Hook.fail_first[0] = False
        self.send_response(code)
        self.end_headers()

    def log_message(self, *a):
        pass


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("access")
    data = tmp / "data"
    tok = setup_data(data)
    hook = HTTPServer(("127.0.0.1", 0), Hook)
    threading.Thread(target=hook.serve_forever, daemon=True).start()
    srv = Server(data, "--escalate-after", "1", "--check-every", "0.3").start()
    users = {u: login(srv.url, u, ADMIN_PW if u == "admin" else CLIN_PW) for u in ("admin", "dr_a", "dr_b", "viewer_a")}
    yield {"srv": srv, "tok": tok, "users": users, "hook": hook, "tmp": tmp}
    srv.stop()
    hook.shutdown()


def _paths(tmp):
    app = create_app(ServeConfig(tmp / "openapi-only"))
    return app.openapi()["paths"]


def test_every_endpoint_without_credentials_is_401(env):
    base = env["srv"].url
    n = 0
    for path, ops in _paths(env["tmp"]).items():
        # public: health, sign-in, and the FHIR CapabilityStatement (public by FHIR convention)
        if path in ("/api/v1/health", "/api/v1/auth/login", "/api/v1/fhir/metadata"):
            continue
        url = base + path.replace("{pid}", "p1").replace("{did}", "d1").replace("{aid}", "1").replace("{wid}", "1")
        url = url.replace("{username}", "dr_a").replace("{stream}", "s").replace("{seq}", "0")
        for method in ops:
            r = httpx.request(method.upper(), url, json={} if method in ("post", "put", "patch") else None)
            assert r.status_code == 401, (method, path, r.status_code, r.text)
            assert r.headers["content-type"].startswith("application/problem+json")
            n += 1
    assert n > 30


def test_other_clinicians_patient_is_not_found(env):
    base, a = env["srv"].url, auth(env["users"]["dr_a"])
    for sub in ("", "/status", "/epochs", "/events", "/days", "/completeness", "/alerts", "/report", "/devices"):
        other = httpx.get(f"{base}/api/v1/patients/p2{sub}", headers=a)
        missing = httpx.get(f"{base}/api/v1/patients/nope{sub}", headers=a)
        assert other.status_code == missing.status_code == 404, sub
        assert other.json()["title"] == missing.json()["title"]
    assert httpx.get(f"{base}/api/v1/devices/d2", headers=a).status_code == 404
    ids = [p["id"] for p in httpx.get(f"{base}/api/v1/patients", headers=a).json()["items"]]
    assert ids == ["p1"]
    assert httpx.get(f"{base}/api/v1/alerts?patient_id=p2", headers=a).status_code == 404
    # admin-only endpoints
    assert httpx.get(f"{base}/api/v1/users", headers=a).status_code == 403
    assert httpx.get(f"{base}/api/v1/audit", headers=a).status_code == 403


def test_injection_in_names_is_stored_verbatim_and_escaped_in_html(env):
    base, adm = env["srv"].url, auth(env["users"]["admin"])
    evil = "<script>alert(1)</script>' OR 1=1; DROP TABLE patients;--"
    r = httpx.post(f"{base}/api/v1/patients", json={"id": "p-evil", "name": evil}, headers=adm)
    assert r.status_code == 201 and r.json()["name"] == evil
    assert httpx.post(f"{base}/api/v1/patients", json={"id": "p'1", "name": "x"}, headers=adm).status_code == 422
    r = httpx.get(f"{base}/api/v1/patients", params={"q": "' OR 1=1 --"}, headers=adm)
    assert r.status_code == 200 and r.json()["items"] == []
    r = httpx.get(f"{base}/api/v1/patients", params={"q": "%"}, headers=adm)
    assert [p["id"] for p in r.json()["items"]] == []  # % is literal, not a wildcard
    r = httpx.get(f"{base}/api/v1/patients", params={"q": "DROP TABLE"}, headers=adm)
    assert {p["id"] for p in r.json()["items"]} == {"p2", "p-evil"}
    html = httpx.get(f"{base}/api/v1/patients/p-evil/report", headers=adm).text
    assert "<script>alert(1)</script>" not in html and "&lt;script&gt;" in html
    assert httpx.get(f"{base}/api/v1/patients/p1", headers=adm).json()["name"] == "Ann <b>Example</b>"


def test_login_is_rate_limited_and_sessions_expire_on_logout(env):
    base = env["srv"].url
    for _ in range(5):
        r = httpx.post(f"{base}/api/v1/auth/login", json={"username": "dr_b", "password": "wrong-password"})
        assert r.status_code == 401 and r.json()["code"] == "bad-credentials"
    r = httpx.post(f"{base}/api/v1/auth/login", json={"username": "dr_b", "password": CLIN_PW})
    assert r.status_code == 429 and int(r.headers["retry-after"]) > 0
    t = login(base, "viewer_a", CLIN_PW)
    assert httpx.get(f"{base}/api/v1/auth/me", headers=auth(t)).json()["role"] == "viewer"
    assert httpx.post(f"{base}/api/v1/auth/logout", headers=auth(t)).status_code == 204
    assert httpx.get(f"{base}/api/v1/auth/me", headers=auth(t)).status_code == 401
    # the cookie works like the bearer token
    r = httpx.post(f"{base}/api/v1/auth/login", json={"username": "viewer_a", "password": CLIN_PW})
    assert "httponly" in r.headers["set-cookie"].lower() and "samesite=strict" in r.headers["set-cookie"].lower()
    assert httpx.get(f"{base}/api/v1/auth/me", cookies={"kinetrack_session": r.json()["token"]}).status_code == 200


async def _ws_flow(env):
    srv, tok, users = env["srv"], env["tok"], env["users"]
    ws_url = srv.url.replace("http", "ws") + "/api/v1/ws"
    with pytest.raises(ConnectionClosed) as e:
        async with websockets.connect(ws_url) as ws:
            await ws.recv()
    assert e.value.rcvd.code == 4401
    a = await websockets.connect(f"{ws_url}?token={users['dr_a']}")
    b = await websockets.connect(f"{ws_url}?token={users['dr_b']}")
    adm = await websockets.connect(f"{ws_url}?token={users['admin']}")
    for ws in (a, b, adm):
        assert json.loads(await ws.recv())["type"] == "hello"
        await ws.send(json.dumps({"type": "subscribe", "topics": ["alerts"]}))
        assert json.loads(await ws.recv())["type"] == "subscribed"
    await a.send(json.dumps({"type": "subscribe", "topics": ["live"], "patient_id": "p2"}))
    assert json.loads(await a.recv())["type"] == "error"  # not dr_a's patient
    await a.send(json.dumps({"type": "subscribe", "topics": ["live"], "patient_id": "p1"}))
    assert json.loads(await a.recv())["type"] == "subscribed"

    def upload():
        with httpx.Client(base_url=srv.url) as c:
            register(c, "d1", "ws", tok["d1"])
            for i, (o, data) in enumerate(cut(fall_bytes(), 660)):
                assert send(c, "d1", "ws", i, o, data, tok["d1"]).status_code == 200

    await asyncio.to_thread(upload)
    got, live = None, 0
    while got is None or live == 0:
        m = json.loads(await asyncio.wait_for(a.recv(), 30))
        if m["type"] == "live":
            live += 1
            assert len(m["t"]) == len(m["quat"]) == len(m["t_utc"])
        if m["type"] == "alert" and m["alert"]["rule"] == "fall" and m["event"] == "new":
            got = m
    assert live > 0 and got["event"] == "new" and got["alert"]["patient_id"] == "p1"
    # escalation (after 1 s unacknowledged) reaches the admin
    while True:
        m = json.loads(await asyncio.wait_for(adm.recv(), 30))
        if m["type"] == "alert" and m["event"] == "escalated":
            break
    # dr_b sees nothing of p1
    with pytest.raises(asyncio.TimeoutError):
        while True:
            m = json.loads(await asyncio.wait_for(b.recv(), 1.0))
            assert m.get("alert", {}).get("patient_id") != "p1"
    for ws in (a, b, adm):
        await ws.close()
    return got["alert"]


def test_alert_push_lifecycle_webhook_and_audit(env):
    srv, users = env["srv"], env["users"]
    base = srv.url
    secret = "a-webhook-secret-123"
    r = httpx.post(
        f"{base}/api/v1/webhooks",
        json={"url": f"http://127.0.0.1:{env['hook'].server_port}/hook", "secret": secret, "events": ["alert.new"]},
        headers=auth(users["admin"]),
    )
    assert r.status_code == 201
    alert = asyncio.run(_ws_flow(env))
    aid = alert["id"]
    # viewer may read but not act
    v = auth(users["viewer_a"])
    assert httpx.get(f"{base}/api/v1/alerts/{aid}", headers=v).status_code == 200
    assert httpx.post(f"{base}/api/v1/alerts/{aid}/acknowledge", json={}, headers=v).status_code == 403
    assert (
        httpx.post(f"{base}/api/v1/alerts/{aid}/acknowledge", json={}, headers=auth(users["dr_b"])).status_code == 404
    )
    a = auth(users["dr_a"])
    r = httpx.post(f"{base}/api/v1/alerts/{aid}/acknowledge", json={"note": "called the patient"}, headers=a)
    assert r.status_code == 200 and r.json()["state"] == "acknowledged" and r.json()["acknowledged_by"] == "dr_a"
    assert httpx.post(f"{base}/api/v1/alerts/{aid}/acknowledge", json={}, headers=a).status_code == 409
    r = httpx.post(f"{base}/api/v1/alerts/{aid}/resolve", json={"note": "<i>ok</i>"}, headers=a)
    hist = r.json()["history"]
    assert [h["action"] for h in hist] == ["raised", "escalated", "acknowledged", "resolved"]
    assert hist[2]["by"] == "dr_a" and hist[2]["note"] == "called the patient"
    # webhook: signed, retried after the receiver's first failure
    assert wait_for(lambda: len(Hook.calls) >= 2, 20)
    headers, body = Hook.calls[-1]
    want = (
        "sha256="
        + hmac.new(secret.encode(), headers["X-Kinetrack-Timestamp"].encode() + b"." + body, hashlib.sha256).hexdigest()
    )
    assert headers["X-Kinetrack-Signature"] == want
    assert json.loads(body)["alert"]["id"] == aid and Hook.calls[0][1] == body
    # audit: reads and changes recorded, chain intact
    adm = auth(users["admin"])
    items = httpx.get(f"{base}/api/v1/audit", params={"patient_id": "p1", "limit": 1000}, headers=adm).json()["items"]
    actions = {i["action"] for i in items}
    assert {"alert.acknowledged", "alert.resolved", "alert.read", "patient.live"} <= actions
    assert all(
        items[k]["prev_hash"] == items[k - 1]["hash"]
        for k in range(1, len(items))
        if items[k]["id"] == items[k - 1]["id"] + 1
    )
    assert httpx.get(f"{base}/api/v1/audit/verify", headers=adm).json()["ok"] is True


def test_pagination_walks_every_item_once(env):
    base, adm = env["srv"].url, auth(env["users"]["admin"])
    for i in range(7):
        assert (
            httpx.post(f"{base}/api/v1/patients", json={"id": f"pg{i}", "name": f"Page {i}"}, headers=adm).status_code
            == 201
        )
    seen, cursor = [], None
    while True:
        r = httpx.get(
            f"{base}/api/v1/patients", params={"limit": 3, **({"cursor": cursor} if cursor else {})}, headers=adm
        ).json()
        seen += [p["id"] for p in r["items"]]
        cursor = r["next_cursor"]
        if cursor is None:
            break
    assert len(seen) == len(set(seen)) and {f"pg{i}" for i in range(7)} <= set(seen)
    assert httpx.get(f"{base}/api/v1/patients", params={"cursor": "garbage!"}, headers=adm).status_code == 400
