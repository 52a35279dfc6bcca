"""The WebSocket side of `kinetrack bench serve` (`--transport ws`): simulated gateways, each one
long-lived connection to `/api/v1/ingest/ws` carrying `--devices-per-gateway` devices (a care
home's gateway serves several sensors), one frame per chunk period with each device's next
chunk, sent at real time. Chunk bytes and their SHA-256 are prepared once (the generator must
measure the server, not itself); each chunk is still signed for its connection."""

from __future__ import annotations

import asyncio
import hashlib
import json
import time
import zlib

from ..serve.ingest_wire import WS_PATH, chunk_key, encode_chunk, encode_frame, sign_wire

FRAME = 28
RATE_HZ = 100.0


class Slices:
    """The stream cut into chunk-period slices, each with its SHA-256 (computed once)."""

    def __init__(self, raw: bytes, chunk_s: float) -> None:
        self.per = int(chunk_s * RATE_HZ) * FRAME
        self.n = max(1, len(raw) // self.per)
        self.raw = raw
        self._sha: dict[int, bytes] = {}

    def get(self, seq: int) -> tuple[bytes, bytes]:
        i = seq % self.n
        data = self.raw[i * self.per : (i + 1) * self.per]
        sha = self._sha.get(i)
        if sha is None:
            sha = self._sha[i] = hashlib.sha256(data).digest()
        return data, sha


class Pacer:
    """Real time for one sender: `await next()` returns at its next period's due time (False
    once past `until`), noting how late it woke in `lag`. Senders start at different phases, as
    real devices do: spread over the session's emission period, or every stream would emit its
    settled epochs in the same second."""

    def __init__(self, name: str, chunk_s: float, t0: float, until: float, lag: list) -> None:
        from ..serve.live import LIVE_EMIT_EVERY_S

        self.phase = (zlib.crc32(name.encode()) % 1000) / 1000.0 * max(chunk_s, LIVE_EMIT_EVERY_S)
        self.chunk_s, self.t0, self.until, self.lag, self.k = chunk_s, t0, until, lag, 0

    async def next(self) -> bool:
        self.k += 1
        due = self.t0 + self.phase + self.k * self.chunk_s
        if due > self.until:
            return False
        now = time.monotonic()
        if due > now:
            await asyncio.sleep(due - now)
        self.lag.append(time.monotonic() - due)
        return True


async def gateway_live(url: str, devices: list, slices: Slices, chunk_s: float, t0: float, until: float, acks, lag):
    """One gateway: connect, hello with its devices' tokens, then a frame per period until
    `until`; a device's seq advances when its chunk is acknowledged (`stored`/`duplicate`)."""
    import websockets

    keys = [chunk_key(d.token) for d in devices]
    pace = Pacer(devices[0].did, chunk_s, t0, until, lag)
    ws = None
    try:
        while await pace.next():
            try:
                if ws is None:
                    ws = await websockets.connect(
                        url.replace("http", "ws", 1) + WS_PATH, max_size=None, compression=None
                    )
                    await ws.send(json.dumps({"type": "hello", "tokens": [d.token for d in devices]}))
                    nonce = json.loads(await ws.recv())["nonce"]
                parts = []
                for slot, (d, key) in enumerate(zip(devices, keys)):
                    data, sha = slices.get(d.seq)
                    sig = sign_wire(key, d.did, d.stream, d.seq, d.offset, sha.hex(), nonce)
                    parts.append(encode_chunk(slot, d.stream, d.seq, d.offset, data, sha, sig))
                a = time.monotonic()
                await ws.send(encode_frame(parts))
                answer = json.loads(await ws.recv())
                took = time.monotonic() - a
                for ack in answer.get("acks", ()):
                    if ack["status"] in ("stored", "duplicate"):
                        d = devices[ack["slot"]]
                        acks.append(took)
                        d.seq += 1
                        d.offset += slices.per
            except (OSError, ValueError, KeyError, websockets.WebSocketException):
                # an overloaded server: counted as missing acks, reconnect next period
                if ws is not None:
                    await ws.close()
                ws = None
    finally:
        if ws is not None:
            await ws.close()
