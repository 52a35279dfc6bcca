"""`imu28`: the framed modern-IMU format (docs/wire-imu.md): seven int16 words `raw_0..raw_6`
(acc xyz, gyr xyz, temperature; exactly as sent), the 32-bit µs timestamp latched at the
sample as `tick` / `tick_unwrapped`, plus the sequence counter `seq` and `sensor_id`."""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from .base import WireFormat


def _decoder(profile):
    from .. import _core

    return _core.ImuDecoder()


def _encode(em) -> bytes:
    from .. import _core
    from ..errors import KinetrackError

    seq = np.asarray(em.seq, dtype=np.int64)
    if len(seq) and np.any(np.diff(seq) % 65536 != 1):
        raise KinetrackError("imu28 frames are sent with consecutive sequence numbers")
    n = len(em.send_s)
    return bytes(
        _core.encode_imu(
            np.asarray(em.ticks, dtype=np.int64),
            np.full(n, em.sensor_id, dtype=np.int64),
            FORMAT.words_from_counts(em.data).astype(np.int64),
            int(seq[0]) if n else 0,
        )
    )


FORMAT = WireFormat(
    name="imu28",
    frame_bytes=28,
    words=7,
    raw_type=pa.int16(),
    count_offset=32768,
    unit="frame",
    clock_key="time_us",
    clock_unwrapped_key="time_us_unwrapped",
    clock_bits=32,
    latched_at="sample",
    qc_counters=(
        "bytes_in",
        "frames",
        "crc_errors",
        "bad_lengths",
        "unknown_frames",
        "lost_frames",
        "duplicate_frames",
        "seq_resets",
        "time_wraps",
        "bytes_skipped",
        "bytes_truncated",
        "pending_bytes",
    ),
    make_decoder=_decoder,
    encode=_encode,
    default_profile="modern-imu",
    sequence_counter=True,
    extra=(("seq", pa.int64()), ("sensor_id", pa.int64())),
)
