"""`thesis22`: the thesis device's 22-byte packet (docs/wire-thesis.md): nine unsigned 13-bit
fields `raw_0..raw_8` (uint16), the 16-bit 512 Hz tick latched when the packet is sent."""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from .base import WireFormat


def _decoder(profile):
    from .. import _core

    return _core.ThesisDecoder()


def _encode(em) -> bytes:
    from .. import _core

    return bytes(_core.encode_thesis(np.asarray(em.ticks), np.asarray(em.data)))


FORMAT = WireFormat(
    name="thesis22",
    frame_bytes=22,
    words=9,
    raw_type=pa.uint16(),
    count_offset=0,
    unit="packet",
    clock_key="tick",
    clock_unwrapped_key="tick_unwrapped",
    clock_bits=16,
    latched_at="send",
    qc_counters=(
        "bytes_in",
        "frames",
        "framing_errors",
        "bytes_skipped",
        "bytes_truncated",
        "tick_wraps",
        "gaps",
        "missing_frames",
        "duplicate_ticks",
        "tick_outliers",
        "pending_bytes",
    ),
    make_decoder=_decoder,
    encode=_encode,
    default_profile="thesis-nelson2005",
)
