"""Gateway uploads (device token): register a stream, upload a chunk, ask for the acknowledged
state, heartbeat. See API.md § Ingest for the protocol."""

from __future__ import annotations

import asyncio
import hashlib
import re
import time

from fastapi import APIRouter, Depends, Request, Response
from pydantic import BaseModel, Field

from ...errors import KinetrackError
from ..auth import check_chunk_signature, chunk_message
from ..ingest import MAX_SEQ, ChunkConflict
from ..ingest_wire import WS_PATH
from ..problems import Problem
from ..rawlog import StorageError, StorageFull
from .deps import STREAM_RE, device_from_token, device_from_token_async, own_device, svc

router = APIRouter(tags=["ingest"])
HEX64 = re.compile(r"^[0-9a-fA-F]{64}$")


class StreamIn(BaseModel):
    start_utc: str | None = Field(default=None, max_length=40)
    profile: str | None = Field(default=None, max_length=100)
    placement: str | None = Field(default=None, max_length=32)


class HeartbeatIn(BaseModel):
    gateway_time: str | None = Field(default=None, max_length=40)
    spool_bytes: int | None = Field(default=None, ge=0)
    connected: bool | None = None


def _stream(stream: str) -> str:
    if not STREAM_RE.match(stream):
        raise Problem(
            400, "bad-request", "stream names are 1-100 of A-Z a-z 0-9 . _ - (starting with a letter or digit)"
        )
    return stream


@router.get("/devices/self")
def whoami(dev: dict = Depends(device_from_token)) -> dict:
    """The device a token belongs to (the gateway learns its device id from its token) and the
    ingest transports this server offers besides HTTP (a gateway uses the WebSocket if present)."""
    return {"device_id": dev["id"], "patient_id": dev["patient_id"], "ingest": {"websocket": WS_PATH}}


@router.put("/devices/{did}/streams/{stream}")
def register_stream(
    did: str, stream: str, body: StreamIn, request: Request, dev: dict = Depends(device_from_token)
) -> dict:
    own_device(did, dev)
    s = svc(request)
    _stream(stream)
    from datetime import datetime

    from ...calibrate.profile import builtin_profiles
    from ...session.settings import known_placements

    patient = s.storage.get_patient(dev["patient_id"])
    profile = body.profile or patient["profile"]
    placement = body.placement or patient["placement"]
    if profile not in builtin_profiles():
        raise Problem(422, "validation", f"unknown device profile {profile!r}")
    if placement not in known_placements():
        raise Problem(422, "validation", f"unknown placement {placement!r}")
    start = None
    if body.start_utc:
        try:
            d = datetime.fromisoformat(body.start_utc.replace("Z", "+00:00"))
        except ValueError:
            raise Problem(422, "validation", f"start_utc is not ISO-8601: {body.start_utc!r}") from None
        if d.tzinfo is None:
            raise Problem(422, "validation", "start_utc needs a time zone")
        start = d.timestamp()
    existing = s.storage.get_stream(did, stream)
    if existing is None:
        s.storage.upsert_stream(
            did, stream, dev["patient_id"], start if start is not None else time.time(), profile, placement
        )
        s.storage.append_audit(f"device:{did}", "stream.register", dev["patient_id"], {"stream": stream})
    return s.ingest.answer(did, stream)


@router.get("/devices/{did}/streams/{stream}")
def stream_state(did: str, stream: str, request: Request, dev: dict = Depends(device_from_token)) -> dict:
    own_device(did, dev)
    s = svc(request)
    if s.storage.get_stream(did, _stream(stream)) is None:
        raise Problem(404, "not-found", f"no stream {stream!r}; register it with PUT first")
    return s.ingest.answer(did, stream)


@router.post("/devices/{did}/streams/{stream}/chunks/{seq}")
async def upload_chunk(
    did: str, stream: str, seq: int, request: Request, dev: dict = Depends(device_from_token_async)
) -> dict:
    arrived = time.monotonic()
    own_device(did, dev)
    s = svc(request)
    _stream(stream)
    if not 0 <= seq <= MAX_SEQ:
        raise Problem(400, "bad-request", f"seq must be in 0..{MAX_SEQ}")
    h = request.headers
    try:
        offset = int(h.get("x-kinetrack-offset", ""))
    except ValueError:
        raise Problem(400, "bad-request", "X-Kinetrack-Offset must be an integer") from None
    if not 0 <= offset < (1 << 62):
        raise Problem(400, "bad-request", "X-Kinetrack-Offset must be ≥ 0")
    sha = h.get("x-kinetrack-sha256", "")
    if not HEX64.match(sha):
        raise Problem(400, "bad-request", "X-Kinetrack-SHA256 must be 64 hex digits")
    sent_at, sig = h.get("x-kinetrack-sent-at", ""), h.get("x-kinetrack-signature", "")
    try:
        sent = float(sent_at)
    except ValueError:
        raise Problem(400, "bad-request", "X-Kinetrack-Sent-At must be unix seconds") from None
    if not HEX64.match(sig):
        raise Problem(400, "bad-request", "X-Kinetrack-Signature must be 64 hex digits")
    limit = s.config.max_chunk_bytes
    declared = h.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise Problem(413, "chunk-too-large", f"a chunk may be at most {limit} bytes")
    if not check_chunk_signature(dev["token_hash"], sig, chunk_message(did, stream, seq, offset, sha.lower(), sent_at)):
        raise Problem(401, "bad-signature", "the chunk signature does not match")
    if abs(time.time() - sent) > s.config.signature_window_s:
        raise Problem(
            401,
            "bad-signature",
            f"Sent-At is more than {s.config.signature_window_s:g} s from server time (a replayed request?)",
        )
    body = bytearray()
    async for part in request.stream():
        body += part
        if len(body) > limit:
            raise Problem(413, "chunk-too-large", f"a chunk may be at most {limit} bytes")
    if not body:
        raise Problem(400, "bad-request", "empty chunk")
    data = bytes(body)
    if hashlib.sha256(data).hexdigest() != sha.lower():
        raise Problem(422, "sha256-mismatch", "the body's SHA-256 differs from X-Kinetrack-SHA256")
    if s.ingest.ack_state(did, stream) is None:  # cached after the first chunk (no query per request)
        raise Problem(404, "not-found", f"no stream {stream!r}; register it with PUT first")
    try:
        fut = s.ingest.submit(did, stream, seq, offset, sha.lower(), data, arrived)
        return await asyncio.wrap_future(fut)
    except (KinetrackError, StorageError) as exc:
        raise submit_problem(exc) from None


def submit_problem(exc: Exception) -> Problem:
    """The answer to a chunk `Ingest` refused or could not store (HTTP and WebSocket ingest)."""
    if isinstance(exc, ChunkConflict):
        return Problem(409, exc.slug, str(exc))
    if isinstance(exc, StorageFull):
        return Problem(507, "storage-full", f"{exc}; keep the chunk and retry later", {"Retry-After": "30"})
    if isinstance(exc, StorageError):
        return Problem(503, "storage-error", f"{exc}; retry later", {"Retry-After": "10"})
    if isinstance(exc, KinetrackError):
        return Problem(404, "not-found", str(exc))
    raise exc


@router.post("/devices/{did}/heartbeat", status_code=204)
def heartbeat(did: str, body: HeartbeatIn, request: Request, dev: dict = Depends(device_from_token)) -> Response:
    own_device(did, dev)
    svc(request).storage.heartbeat(did, time.time(), body.model_dump())
    return Response(status_code=204)
