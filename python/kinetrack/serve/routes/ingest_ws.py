"""Gateway ingest over one long-lived WebSocket (`/api/v1/ingest/ws`, API.md § Ingest over
WebSocket): a gateway authenticates each of its devices once (hello with device tokens), then
sends binary frames (`serve.ingest_wire`) of one or more devices' chunks; each chunk is checked
as an HTTP upload is (its device's token still valid, the signature, SHA-256, size, seq and
offset) and handed to the same `Ingest` (bytes fsynced before the ack, idempotent, gaps). The
server answers every frame with one `acks` text message, one entry per chunk in the frame's
order: the HTTP answer (`stored`/`duplicate`, `ack_seq`, `gaps`) or an RFC 9457 problem. No
per-chunk HTTP request: that is the point (see docs/serve.md § Figures)."""

from __future__ import annotations

import asyncio
import concurrent.futures as cf
import hashlib
import json
import logging
import secrets
import threading
import time
from http import HTTPStatus

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from ..auth import check_chunk_signature, chunk_message, token_hash
from ..ingest import MAX_SEQ
from ..ingest_wire import MAX_FRAME_CHUNKS, MAX_GATEWAY_DEVICES, WS_PATH, FrameError, WireChunk, decode_frame
from ..problems import TYPE_BASE, Problem
from .deps import STREAM_RE
from .ingest import submit_problem

router = APIRouter(tags=["ingest"])
log = logging.getLogger("kinetrack.serve")
HELLO_TIMEOUT_S = 10.0


def problem_doc(status: int, code: str, detail: str) -> dict:
    """The body an HTTP upload would answer with, as a JSON object inside a WebSocket message."""
    return {
        "type": TYPE_BASE + code,
        "title": HTTPStatus(status).phrase,
        "status": status,
        "detail": detail,
        "instance": WS_PATH,
        "code": code,
    }


class _Device:
    __slots__ = ("id", "patient_id", "token_hash")

    def __init__(self, dev: dict) -> None:
        self.id, self.patient_id, self.token_hash = dev["id"], dev["patient_id"], dev["token_hash"]


async def _device(service, h: str) -> dict | None:
    hit, dev = service.device_cache_peek(h)
    if not hit:
        dev = await asyncio.to_thread(service.device_cache_get, h)
    return None if dev is None or dev["revoked"] else dev


async def _hello(ws: WebSocket, service) -> tuple[list[_Device | None], str] | None:
    try:
        msg = json.loads(await asyncio.wait_for(ws.receive_text(), HELLO_TIMEOUT_S))
        tokens = msg["tokens"] if msg.get("type") == "hello" else None
    except (asyncio.TimeoutError, ValueError, KeyError, TypeError, AttributeError):
        tokens = None
    if (
        not isinstance(tokens, list)
        or not 0 < len(tokens) <= MAX_GATEWAY_DEVICES
        or not all(isinstance(t, str) for t in tokens)
    ):
        detail = f'first message: {{"type": "hello", "tokens": [1..{MAX_GATEWAY_DEVICES} device tokens]}}'
        await ws.send_text(json.dumps({"type": "error", "problem": problem_doc(400, "bad-request", detail)}))
        await ws.close(code=4400, reason="bad-request")
        return None
    slots: list[_Device | None] = []
    answer = []
    for i, t in enumerate(tokens):
        dev = await _device(service, token_hash(t))
        if dev is None:
            slots.append(None)
            detail = "the device token is not valid or was revoked"
            answer.append({"slot": i, "problem": problem_doc(401, "unauthenticated", detail)})
        else:
            slots.append(_Device(dev))
            answer.append({"slot": i, "device_id": dev["id"], "patient_id": dev["patient_id"]})
    nonce = secrets.token_hex(16)
    welcome = {
        "type": "welcome",
        "nonce": nonce,
        "devices": answer,
        "max_chunk_bytes": service.config.max_chunk_bytes,
        "max_frame_chunks": MAX_FRAME_CHUNKS,
    }
    await ws.send_text(json.dumps(welcome))
    if not any(slots):
        await ws.close(code=4401, reason="unauthenticated")
        return None
    return slots, nonce


async def _check(service, slots, nonce: str, c: WireChunk) -> _Device:
    """The chunk's device, or a Problem (the same checks and answers as the HTTP upload)."""
    dev = slots[c.slot] if c.slot < len(slots) else None
    if dev is None:
        raise Problem(401, "unauthenticated", f"slot {c.slot} has no authenticated device on this connection")
    now = await _device(service, dev.token_hash)  # revoked since the hello?
    if now is None:
        slots[c.slot] = None
        raise Problem(401, "unauthenticated", "the device token is not valid or was revoked")
    if not STREAM_RE.match(c.stream):
        raise Problem(
            400, "bad-request", "stream names are 1-100 of A-Z a-z 0-9 . _ - (starting with a letter or digit)"
        )
    if not 0 <= c.seq <= MAX_SEQ:
        raise Problem(400, "bad-request", f"seq must be in 0..{MAX_SEQ}")
    if c.offset >= 1 << 62:
        raise Problem(400, "bad-request", "the byte offset is out of range")
    limit = service.config.max_chunk_bytes
    if len(c.data) > limit:
        raise Problem(413, "chunk-too-large", f"a chunk may be at most {limit} bytes")
    if not c.data:
        raise Problem(400, "bad-request", "empty chunk")
    sha = c.sha256.hex()
    if not check_chunk_signature(
        dev.token_hash, c.signature.hex(), chunk_message(dev.id, c.stream, c.seq, c.offset, sha, nonce)
    ):
        raise Problem(401, "bad-signature", "the chunk signature does not match (signed for another connection?)")
    if hashlib.sha256(c.data).digest() != c.sha256:
        raise Problem(422, "sha256-mismatch", "the chunk's SHA-256 differs from its bytes")
    if service.ingest.ack_state(dev.id, c.stream) is None:
        raise Problem(404, "not-found", f"no stream {c.stream!r}; register it with PUT first")
    return dev


def _all_done(loop: asyncio.AbstractEventLoop, futures: list[cf.Future]) -> asyncio.Future:
    """One event-loop future resolved when every ingest future is (one wake-up per frame)."""
    done = loop.create_future()
    if not futures:
        done.set_result(None)
        return done
    left, lock = [len(futures)], threading.Lock()

    def finish() -> None:
        if not done.done():
            done.set_result(None)

    def one(_f) -> None:
        with lock:
            left[0] -= 1
            last = left[0] == 0
        if last:
            loop.call_soon_threadsafe(finish)

    for f in futures:
        f.add_done_callback(one)
    return done


def _refusal(exc: Exception) -> Problem:
    try:
        return submit_problem(exc)
    except Exception:  # noqa: BLE001 - a bug: answered 500 for this chunk, logged, the rest go on
        log.exception("ingest over WebSocket failed")
        return Problem(500, "internal", "internal error (logged on the server)")


def _entry(c: WireChunk, r) -> dict:
    head = {"slot": c.slot, "stream": c.stream, "seq": c.seq}
    if isinstance(r, cf.Future):
        try:
            return {**head, **r.result()}
        except Exception as exc:  # noqa: BLE001 - storage full/error: mapped as the HTTP route maps it
            r = _refusal(exc)
    return {**head, "status": "refused", "problem": problem_doc(r.status, r.code, r.detail)}


@router.websocket("/ingest/ws")
async def ingest_socket(ws: WebSocket) -> None:
    service = ws.app.state.svc
    await ws.accept()
    hello = await _hello(ws, service)
    if hello is None:
        return
    slots, nonce = hello
    loop = asyncio.get_running_loop()
    out: asyncio.Queue = asyncio.Queue()

    async def sender() -> None:
        while True:
            item = await out.get()
            if item is None:
                return
            if isinstance(item, str):
                await ws.send_text(item)
                continue
            chunks, results, done = item
            await done
            await ws.send_text(json.dumps({"type": "acks", "acks": [_entry(c, r) for c, r in zip(chunks, results)]}))

    task = asyncio.create_task(sender())
    try:
        while True:
            msg = await ws.receive()
            if msg["type"] == "websocket.disconnect":
                break
            arrived = time.monotonic()
            buf = msg.get("bytes")
            if buf is None:
                detail = "after the hello, send binary frames (serve/ingest_wire.py)"
                await out.put(json.dumps({"type": "error", "problem": problem_doc(400, "bad-request", detail)}))
                continue
            try:
                chunks = decode_frame(buf)
            except FrameError as exc:
                await out.put(json.dumps({"type": "error", "problem": problem_doc(400, "bad-frame", str(exc))}))
                continue
            results: list = []
            for c in chunks:
                try:
                    dev = await _check(service, slots, nonce, c)
                    results.append(
                        service.ingest.submit(dev.id, c.stream, c.seq, c.offset, c.sha256.hex(), c.data, arrived)
                    )
                except Problem as p:
                    results.append(p)
                except Exception as exc:  # noqa: BLE001 - conflicts etc.: the HTTP route's answers
                    results.append(_refusal(exc))
            await out.put((chunks, results, _all_done(loop, [r for r in results if isinstance(r, cf.Future)])))
    except WebSocketDisconnect:
        pass
    finally:
        await out.put(None)
        try:
            await task
        except Exception:  # noqa: BLE001 - the peer went away while acks were being sent
            pass
