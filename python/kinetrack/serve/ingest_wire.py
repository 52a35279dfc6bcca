"""The binary frame of the gateway WebSocket ingest (`/api/v1/ingest/ws`, API.md § Ingest over
WebSocket), written by gateways and read by the server: one frame carries the chunks of one or
more devices of a gateway, each with the same fields as the HTTP upload (device slot, stream,
seq, byte offset, SHA-256) and its own signature.

Frame (big-endian): ``b"KT"``, version (u8), chunk count (u16), then per chunk: slot (u16, the
device's index in the connection's hello), stream name length (u8) and name (ASCII), seq (u32),
byte offset (u64), length (u32), SHA-256 of the bytes (32 bytes), HMAC-SHA256 (32 bytes), the
bytes. The HMAC is keyed by SHA-256(device token) over `auth.chunk_message` with the
connection's nonce (sent by the server in its welcome) in place of the HTTP Sent-At, so a frame
recorded on one connection does not verify on another."""

from __future__ import annotations

import hashlib
import hmac
import struct
from dataclasses import dataclass

from ..errors import KinetrackError
from .auth import chunk_message

MAGIC = b"KT"
VERSION = 1
FRAME_HEAD = struct.Struct(">2sBH")  # magic, version, chunk count
CHUNK_HEAD = struct.Struct(">HB")  # slot, stream name length
CHUNK_FIXED = struct.Struct(">IQI32s32s")  # seq, offset, length, sha256, hmac
MAX_FRAME_CHUNKS = 1024
MAX_GATEWAY_DEVICES = 1024
MAX_FRAME_BYTES = 2 << 20  # the server's WebSocket message limit: one 1-MiB chunk fits with room
WS_PATH = "/api/v1/ingest/ws"


class FrameError(KinetrackError):
    """A frame that cannot be read (wrong magic or version, truncated, trailing bytes)."""


@dataclass(frozen=True)
class WireChunk:
    slot: int
    stream: str
    seq: int
    offset: int
    sha256: bytes
    signature: bytes
    data: bytes


def chunk_key(token: str) -> bytes:
    """The signing key of a device: SHA-256 of its token (the only form the server keeps)."""
    return hashlib.sha256(token.encode()).digest()


def sign_wire(key: bytes, device_id: str, stream: str, seq: int, offset: int, sha_hex: str, nonce: str) -> bytes:
    return hmac.new(key, chunk_message(device_id, stream, seq, offset, sha_hex, nonce), hashlib.sha256).digest()


def encode_chunk(slot: int, stream: str, seq: int, offset: int, data: bytes, sha: bytes, signature: bytes) -> bytes:
    name = stream.encode("ascii")
    return (
        CHUNK_HEAD.pack(slot, len(name)) + name + CHUNK_FIXED.pack(seq, offset, len(data), sha, signature) + bytes(data)
    )


def encode_frame(chunks: list[bytes]) -> bytes:
    """A frame of chunks already encoded with `encode_chunk`."""
    if not 0 < len(chunks) <= MAX_FRAME_CHUNKS:
        raise FrameError(f"a frame carries 1..{MAX_FRAME_CHUNKS} chunks, not {len(chunks)}")
    return FRAME_HEAD.pack(MAGIC, VERSION, len(chunks)) + b"".join(chunks)


def decode_frame(buf: bytes) -> list[WireChunk]:
    """The chunks of a frame; a frame that cannot be read whole raises FrameError (nothing of it
    is used)."""
    mv = memoryview(buf)
    if len(mv) < FRAME_HEAD.size:
        raise FrameError(f"a frame is at least {FRAME_HEAD.size} bytes, got {len(mv)}")
    magic, version, count = FRAME_HEAD.unpack_from(mv, 0)
    if magic != MAGIC:
        raise FrameError("not a kinetrack ingest frame (magic)")
    if version != VERSION:
        raise FrameError(f"frame version {version} is not supported (this server reads {VERSION})")
    if not 0 < count <= MAX_FRAME_CHUNKS:
        raise FrameError(f"a frame carries 1..{MAX_FRAME_CHUNKS} chunks, not {count}")
    pos, out = FRAME_HEAD.size, []
    for i in range(count):
        if pos + CHUNK_HEAD.size > len(mv):
            raise FrameError(f"frame truncated in chunk {i}'s header")
        slot, n = CHUNK_HEAD.unpack_from(mv, pos)
        pos += CHUNK_HEAD.size
        end = pos + n + CHUNK_FIXED.size
        if end > len(mv):
            raise FrameError(f"frame truncated in chunk {i}'s header")
        try:
            stream = bytes(mv[pos : pos + n]).decode("ascii")
        except UnicodeDecodeError:
            raise FrameError(f"chunk {i}'s stream name is not ASCII") from None
        seq, offset, length, sha, sig = CHUNK_FIXED.unpack_from(mv, pos + n)
        if end + length > len(mv):
            raise FrameError(f"frame truncated in chunk {i}'s bytes ({length} declared)")
        out.append(WireChunk(slot, stream, seq, offset, sha, sig, bytes(mv[end : end + length])))
        pos = end + length
    if pos != len(mv):
        raise FrameError(f"{len(mv) - pos} bytes after the frame's last chunk")
    return out
