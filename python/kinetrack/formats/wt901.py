"""`wt901`: the WitMotion WT901 serial protocol (docs/wire-wt901.md). Per sample the device
sends three 11-byte packets — 0x51 acceleration (acc xyz, temperature), 0x52 angular rate
(gyr xyz, temperature), 0x53 angle (roll, pitch, yaw, version) — each `0x55, type, four
little-endian int16 words, checksum` (low byte of the sum of the first ten bytes). The table
holds seven int16 words `raw_0..raw_6` (acc xyz, gyr xyz, the acc packet's temperature) and
the device's own angle words `angle_roll` / `angle_pitch` / `angle_yaw`; `tick` is the sample
index (the device sends no clock), time = index / the profile's `nominal_rate_hz`.

The decoder is the core's (`crates/kinetrack-core/src/wire/wt901.rs`); the encoder here is the
device side, used by the emulator, and is written apart from the decoder so each checks the
other; the golden vectors (tests/vectors/wt901) are packed by their own builder, apart from both."""

from __future__ import annotations

import struct

import numpy as np
import pyarrow as pa

from .base import WireFormat, profile_value

HEADER = 0x55
TYPE_TIME, TYPE_ACC, TYPE_GYR, TYPE_ANGLE, TYPE_MAG = 0x50, 0x51, 0x52, 0x53, 0x54
PACKET_BYTES = 11
ANGLE_VERSION_WORD = 0  # the angle packet's fourth word (firmware version); not decoded
DEFAULT_RATE_HZ = 100.0


def packet(kind: int, words) -> bytes:
    """One packet: header, type, four int16 words little-endian, checksum."""
    body = struct.pack("<BB4h", HEADER, kind, *(int(w) for w in words))
    return body + bytes([sum(body) & 0xFF])


def encode_samples(words: np.ndarray, angle: np.ndarray | None = None) -> bytes:
    """The bytes of samples: words (N, 7) int16 acc xyz, gyr xyz, temperature; angle (N, 3)
    int16 roll, pitch, yaw words (zeros if None). The temperature word goes in both the acc
    and the gyr packet, as the device sends it."""
    words = np.asarray(words, dtype=np.int64)
    n = len(words)
    angle = np.zeros((n, 3), np.int64) if angle is None else np.asarray(angle, dtype=np.int64)
    if words.shape != (n, 7) or angle.shape != (n, 3):
        raise ValueError(f"words must be (N, 7) and angle (N, 3); got {words.shape} and {angle.shape}")
    return b"".join(b"".join(sample_packets(w, a)) for w, a in zip(words, angle))


def sample_packets(words, angle) -> list[bytes]:
    """The three packets of one sample (acc, gyr, angle): words (7,) acc xyz, gyr xyz,
    temperature; angle (3,) roll, pitch, yaw."""
    w, a = words, angle
    return [
        packet(TYPE_ACC, (w[0], w[1], w[2], w[6])),
        packet(TYPE_GYR, (w[3], w[4], w[5], w[6])),
        packet(TYPE_ANGLE, (a[0], a[1], a[2], ANGLE_VERSION_WORD)),
    ]


def angle_words(quat_wxyz: np.ndarray) -> np.ndarray:
    """(N, 3) int16 roll, pitch, yaw words (word = degrees / 180 · 32768) of sensor→earth
    quaternions: what the device's own attitude output would read (Z-Y-X angles)."""
    q = np.asarray(quat_wxyz, dtype=np.float64).reshape(-1, 4)
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    deg = np.degrees(np.column_stack([roll, pitch, yaw]))
    return np.clip(np.round(deg / 180.0 * 32768.0), -32768, 32767).astype(np.int16)


def _decoder(profile):
    from .. import _core

    return _core.Wt901Decoder(rate_hz=float(profile_value(profile, "nominal_rate_hz", DEFAULT_RATE_HZ)))


def _encode(em) -> bytes:
    return encode_samples(FORMAT.words_from_counts(em.data), getattr(em, "angle", None))


FORMAT = WireFormat(
    name="wt901",
    frame_bytes=3 * PACKET_BYTES,
    words=7,
    raw_type=pa.int16(),
    count_offset=32768,
    unit="sample",
    clock_key="tick",
    clock_unwrapped_key="tick_unwrapped",
    clock_bits=None,
    latched_at="sample",
    qc_counters=(
        "bytes_in",
        "packets",
        "frames",
        "checksum_errors",
        "other_packets",
        "dropped_packets",
        "incomplete_samples",
        "bytes_skipped",
        "bytes_truncated",
        "pending_bytes",
    ),
    make_decoder=_decoder,
    encode=_encode,
    default_profile="witmotion-wt901",
    extra=(("angle_roll", pa.int64()), ("angle_pitch", pa.int64()), ("angle_yaw", pa.int64())),
    attitude_words=angle_words,
)
