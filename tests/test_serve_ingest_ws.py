"""The gateway WebSocket ingest (`/api/v1/ingest/ws`) against a real `kinetrack serve`: the
same guarantees as the HTTP upload — acknowledged bytes are on disk before the ack, a repeat is
`duplicate`, out of order is kept with its gap, the ack is the highest contiguous seq, a frame
replayed from another connection or wrongly signed is refused, a malformed frame is refused
without affecting the connection or other chunks, a wrong or revoked token cannot upload — and
one frame carrying several devices' chunks, each acknowledged on its own."""

from __future__ import annotations

import hashlib
import json
import time

import pytest
from websockets.sync.client import connect

from kinetrack.serve.ingest_wire import WS_PATH, chunk_key, encode_chunk, encode_frame, sign_wire
from kinetrack.serve.rawlog import RawLog
from kinetrack.serve.storage import open_storage
from serve_harness import ADMIN_PW, api_client, auth, cut, login, register, served

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with served(tmp_path_factory.mktemp("ingest-ws") / "data") as s:
        yield s


@pytest.fixture()
def client(server):
    with api_client(server) as c:
        yield c


class Gateway:
    """A minimal gateway over the WebSocket, written from API.md (independent of the uploader)."""

    def __init__(self, url: str, tokens: list[str]) -> None:
        self._conn = connect(url.replace("http", "ws", 1) + WS_PATH, compression=None)
        self.ws = self._conn.__enter__()
        self.ws.send(json.dumps({"type": "hello", "tokens": tokens}))
        self.welcome = json.loads(self.ws.recv(timeout=10))
        self.tokens = tokens

    def chunk(self, slot: int, stream: str, seq: int, offset: int, data: bytes, nonce: str | None = None, **bad):
        devs = self.welcome["devices"]
        did = devs[slot].get("device_id", "d1") if slot < len(devs) else "d1"
        sha = hashlib.sha256(data).digest()
        sig = sign_wire(
            chunk_key(self.tokens[min(slot, len(self.tokens) - 1)]),
            did,
            stream,
            seq,
            offset,
            sha.hex(),
            nonce or self.welcome["nonce"],
        )
        return encode_chunk(slot, stream, seq, offset, bad.get("body", data), bad.get("sha", sha), bad.get("sig", sig))

    def send(self, *chunks: bytes) -> dict:
        self.ws.send(encode_frame(list(chunks)))
        return json.loads(self.ws.recv(timeout=30))

    def close(self) -> None:
        self._conn.__exit__(None, None, None)


def stored(data_dir, did: str, stream: str) -> bytes:
    st = open_storage(f"sqlite:///{data_dir / 'kinetrack.db'}")
    log = RawLog(data_dir / "raw")
    try:
        rows = st.chunks_between(did, stream, 0, 1 << 30)
        return b"".join(log.read(r["segment"], r["position"])[1] for r in rows)
    finally:
        log.close()
        st.engine.dispose()


def test_server_offers_the_websocket(server, client):
    _, tok = server
    me = client.get("/api/v1/devices/self", headers=auth(tok["d1"])).json()
    assert me["ingest"]["websocket"] == WS_PATH


def test_ack_after_durable_duplicate_out_of_order_gap_conflict(server, client):
    srv, tok = server
    register(client, "d1", "ws-order", tok["d1"])
    parts = cut(bytes(range(256)) * 40, 1000)
    gw = Gateway(srv.url, [tok["d1"]])
    try:
        a = gw.send(gw.chunk(0, "ws-order", 0, *parts[0]))["acks"][0]
        assert (a["status"], a["ack_seq"], a["slot"], a["seq"]) == ("stored", 0, 0, 0)
        # write first: what was acknowledged is in the raw log and the index already
        assert stored(srv.data, "d1", "ws-order") == parts[0][1]
        a = gw.send(gw.chunk(0, "ws-order", 0, *parts[0]))["acks"][0]
        assert (a["status"], a["ack_seq"]) == ("duplicate", 0)
        a = gw.send(gw.chunk(0, "ws-order", 3, *parts[3]))["acks"][0]
        assert a["status"] == "stored" and a["ack_seq"] == 0 and a["gaps"] == [[1, 2]]
        acks = gw.send(gw.chunk(0, "ws-order", 2, *parts[2]), gw.chunk(0, "ws-order", 1, *parts[1]))["acks"]
        assert [x["ack_seq"] for x in acks] == [3, 3] and acks[1]["gaps"] == []
        # the same seq with other bytes; an offset that does not continue the previous chunk
        a = gw.send(gw.chunk(0, "ws-order", 1, parts[1][0], b"x" * 1000))["acks"][0]
        assert a["status"] == "refused" and a["problem"]["status"] == 409 and a["problem"]["code"] == "chunk-conflict"
        a = gw.send(gw.chunk(0, "ws-order", 4, parts[4][0] + 1, parts[4][1]))["acks"][0]
        assert a["problem"]["code"] == "offset-conflict"
    finally:
        gw.close()
    st = client.get("/api/v1/devices/d1/streams/ws-order", headers=auth(tok["d1"])).json()
    assert st["ack_seq"] == 3 and stored(srv.data, "d1", "ws-order") == b"".join(p[1] for p in parts[:4])


def test_bad_chunks_are_refused_one_by_one_and_the_rest_is_stored(server, client):
    srv, tok = server
    register(client, "d1", "ws-bad", tok["d1"])
    data = b"\x01" * 100
    gw = Gateway(srv.url, [tok["d1"]])
    try:
        good = gw.chunk(0, "ws-bad", 0, 0, data)
        acks = gw.send(
            gw.chunk(0, "ws-bad", 0, 0, data, sig=b"\x00" * 32),  # wrongly signed
            gw.chunk(0, "ws-bad", 0, 0, data, nonce="another-connection"),  # replayed from elsewhere
            gw.chunk(0, "ws-bad", 0, 0, data, body=b"\x02" * 100),  # bytes differ from their SHA-256
            gw.chunk(0, "ws-bad", 0, 0, b"\x00" * ((1 << 20) + 1)),  # oversized
            gw.chunk(0, "nostream", 0, 0, data),  # not registered
            gw.chunk(5, "ws-bad", 0, 0, data),  # no such device slot
            good,
        )["acks"]
        got = [(a["status"], a.get("problem", {}).get("status"), a.get("problem", {}).get("code")) for a in acks]
        assert got == [
            ("refused", 401, "bad-signature"),
            ("refused", 401, "bad-signature"),
            ("refused", 422, "sha256-mismatch"),
            ("refused", 413, "chunk-too-large"),
            ("refused", 404, "not-found"),
            ("refused", 401, "unauthenticated"),
            ("stored", None, None),
        ]
        # malformed frames: an error message, the connection keeps working
        for frame in (b"KT", b"XX\x01\x00\x01", encode_frame([good])[:-10], encode_frame([good]) + b"\x00"):
            gw.ws.send(frame)
            m = json.loads(gw.ws.recv(timeout=10))
            assert m["type"] == "error" and m["problem"]["status"] == 400 and m["problem"]["code"] == "bad-frame"
        gw.ws.send("not binary")
        assert json.loads(gw.ws.recv(timeout=10))["problem"]["status"] == 400
        a = gw.send(good)["acks"][0]
        assert (a["status"], a["ack_seq"]) == ("duplicate", 0)
    finally:
        gw.close()
    assert stored(srv.data, "d1", "ws-bad") == data  # nothing of the refused chunks was stored


def test_tokens_bind_devices_and_one_frame_carries_several_devices(server, client):
    srv, tok = server
    register(client, "d1", "ws-multi", tok["d1"])
    register(client, "d2", "ws-multi", tok["d2"])
    # a made-up token: its slot is refused, the others work
    gw = Gateway(srv.url, [tok["d1"], "ktd_nonsense", tok["d2"]])
    try:
        devs = gw.welcome["devices"]
        assert devs[0] == {"slot": 0, "device_id": "d1", "patient_id": "p1"}
        assert devs[1]["problem"]["status"] == 401 and devs[2]["device_id"] == "d2"
        acks = gw.send(
            gw.chunk(0, "ws-multi", 0, 0, b"one"),
            gw.chunk(2, "ws-multi", 0, 0, b"two"),
            gw.chunk(1, "ws-multi", 0, 0, b"x"),
        )["acks"]
        assert [(a["slot"], a["status"]) for a in acks] == [(0, "stored"), (2, "stored"), (1, "refused")]
    finally:
        gw.close()
    # each device's bytes went to its own stream (a token uploads only for its own device)
    assert stored(srv.data, "d1", "ws-multi") == b"one" and stored(srv.data, "d2", "ws-multi") == b"two"
    # only bad tokens, or no hello: refused and closed
    with connect(srv.url.replace("http", "ws", 1) + WS_PATH) as ws:
        ws.send(json.dumps({"type": "hello", "tokens": ["ktd_nonsense"]}))
        assert json.loads(ws.recv(timeout=10))["devices"][0]["problem"]["status"] == 401
        with pytest.raises(Exception):
            ws.recv(timeout=10)
        assert ws.close_code == 4401
    with connect(srv.url.replace("http", "ws", 1) + WS_PATH) as ws:
        ws.send("{}")
        assert json.loads(ws.recv(timeout=10))["problem"]["status"] == 400


def test_revoked_token_stops_uploading_on_an_open_connection(server, client):
    srv, tok = server
    admin = login(srv.url, "admin", ADMIN_PW)
    r = client.post("/api/v1/patients/p1/devices", json={"id": "d-wsrev"}, headers=auth(admin))
    t = r.json()["token"]
    register(client, "d-wsrev", "s", t)
    gw = Gateway(srv.url, [t])
    try:
        assert gw.send(gw.chunk(0, "s", 0, 0, b"abc"))["acks"][0]["status"] == "stored"
        assert client.delete("/api/v1/devices/d-wsrev/token", headers=auth(admin)).status_code == 204
        a = gw.send(gw.chunk(0, "s", 1, 3, b"def"))["acks"][0]
        assert a["status"] == "refused" and a["problem"]["status"] == 401
    finally:
        gw.close()
    assert stored(srv.data, "d-wsrev", "s") == b"abc"


def test_uploader_falls_back_to_http_when_the_handshake_is_refused(server, tmp_path):
    """A proxy that does not pass WebSocket upgrades: the server offers the socket, the
    handshake fails, the gateway sends the same chunks by HTTP and nothing is lost."""
    from kinetrack.source.uploader import Uploader

    srv, tok = server

    class BehindProxy(Uploader):
        def _whoami(self) -> None:
            super()._whoami()
            assert self._ws_path == WS_PATH
            self._ws_path = "/api/v1/not-upgraded"  # what the proxy does to the upgrade

    rec = tmp_path / "rec"
    rec.mkdir()
    raw = bytes(range(256)) * 300
    (rec / "raw.bin").write_bytes(raw)
    (rec / "meta.json").write_text(
        json.dumps({"start_time_utc": "2026-12-24T08:00:00Z", "device": "thesis-nelson2005"})
    )
    up = BehindProxy(srv.url, tok["d2"], tmp_path / "spool", chunk_s=0.1, max_chunk_bytes=20_000)
    sp = up.add_recording(rec, live=False)
    up.start()
    try:
        deadline = time.monotonic() + 30
        while not up.idle() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert up.idle(), up.last_error
    finally:
        up.stop()
    assert up.used == "http" and up.stats["sent"] == 4
    assert stored(srv.data, "d2", sp.stream) == raw


def test_one_gateway_link_carries_several_devices_uploads(server, client, tmp_path):
    """A care home's gateway: three devices' uploaders share one WebSocket; frames carry several
    devices' chunks, every device's bytes arrive whole in its own stream."""
    from kinetrack.source.gateway_link import WsLink
    from kinetrack.source.uploader import Uploader

    srv, tok = server
    admin = login(srv.url, "admin", ADMIN_PW)
    t3 = client.post("/api/v1/patients/p2/devices", json={"id": "d-gw3"}, headers=auth(admin)).json()["token"]
    tokens = [tok["d1"], tok["d2"], t3]
    link = WsLink(srv.url + WS_PATH, tokens, timeout_s=30)
    ups, raws = [], []
    for i, t in enumerate(tokens):
        rec = tmp_path / f"rec{i}"
        rec.mkdir()
        raw = bytes((i * 7 + k) % 256 for k in range(40_000))
        (rec / "raw.bin").write_bytes(raw)
        (rec / "meta.json").write_text(json.dumps({"start_time_utc": "2026-12-24T08:00:00Z"}))
        up = Uploader(srv.url, t, tmp_path / f"spool{i}", chunk_s=0.1, max_chunk_bytes=2_000, link=link)
        ups.append((up, up.add_recording(rec, live=False)))
        raws.append(raw)
    for up, _ in ups:
        up.start()
    try:
        deadline = time.monotonic() + 60
        while not all(up.idle() for up, _ in ups) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert all(up.idle() for up, _ in ups), [up.last_error for up, _ in ups]
    finally:
        for up, _ in ups:
            up.stop()
        link.close()
    assert all(up.used == "ws" and up.stats["sent"] == 20 for up, _ in ups)
    assert link.frames < 60  # chunks of several devices shared frames
    for (up, sp), raw, did in zip(ups, raws, ["d1", "d2", "d-gw3"]):
        assert stored(srv.data, did, sp.stream) == raw
