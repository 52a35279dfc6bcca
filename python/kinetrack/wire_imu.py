"""The framed wire format for modern digital IMUs (docs/wire-imu.md): typed wrapper of the Rust
codec.

A 28-byte version-1 frame: sync A5 5A, length, version, 16-bit sequence counter, 32-bit
microsecond timestamp, sensor id, layout kind, seven int16 counts (acc xyz, gyr xyz,
temperature), CRC-16/CCITT-FALSE. Encoding, decoding, resynchronisation, timestamp unwrapping
and loss accounting all run in ``kinetrack._core`` (``crates/kinetrack-core/src/wire/imu.rs``);
this module only gives the results types. The firmware's encoder is ``firmware/core/imu_frame.c``.
"""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np
import numpy.typing as npt

from . import _core
from .wire_types import Counters, FrameColumns, TypedDecoder

FRAME_LEN: int = _core.IMU_FRAME_LEN  # 28 bytes
TIME_HZ: float = 1e6  # the timestamp counts microseconds
#: Data words in frame order; column k of ``ImuFrames.data`` is ``DATA_FIELDS[k]``.
DATA_FIELDS: tuple[str, ...] = tuple(_core.IMU_DATA_FIELDS)


@dataclass(frozen=True, eq=False)  # arrays: compare fields with numpy, not ==
class ImuFrames(FrameColumns):
    """Decoded frames, one row per frame (all sensors of the link, in arrival order)."""

    seq: npt.NDArray[np.int64]  # (N,) 16-bit link sequence counter
    time_us: npt.NDArray[np.int64]  # (N,) raw 32-bit device timestamp, µs
    time_us_unwrapped: npt.NDArray[np.int64]  # (N,) continuous across wraps
    time_s: npt.NDArray[np.float64]  # (N,) time_us_unwrapped / 1e6
    sensor_id: npt.NDArray[np.int64]  # (N,)
    data: npt.NDArray[np.int64]  # (N, 7) raw int16 counts, columns DATA_FIELDS
    byte_offset: npt.NDArray[np.int64]  # (N,) stream position of each frame's sync byte

    @classmethod
    def empty(cls) -> ImuFrames:
        return cls.from_dict(_core.decode_imu(b"")[0])

    @property
    def acc_counts(self) -> npt.NDArray[np.int64]:
        return self.data[:, 0:3]

    @property
    def gyr_counts(self) -> npt.NDArray[np.int64]:
        return self.data[:, 3:6]

    @property
    def temp_counts(self) -> npt.NDArray[np.int64]:
        return self.data[:, 6]

    def sensor(self, sensor_id: int) -> ImuFrames:
        """The frames of one sensor of the link."""
        return self.rows(self.sensor_id == sensor_id)


@dataclass(frozen=True)
class ImuStats(Counters):
    """Counters of a decode; ``bytes_in == 28 * frames + bytes_skipped + pending_bytes``."""

    bytes_in: int
    frames: int
    crc_errors: int  # candidates whose CRC did not match (damaged frames)
    bad_lengths: int  # candidates with an impossible length byte
    unknown_frames: int  # CRC-valid frames of another version or layout (skipped)
    lost_frames: int  # missing sequence numbers
    duplicate_frames: int
    seq_resets: int  # the counter stepped back (device restart)
    time_wraps: int
    bytes_skipped: int
    bytes_truncated: int
    pending_bytes: int


def encode(time_us: npt.ArrayLike, sensor_id: npt.ArrayLike, data: npt.ArrayLike, first_seq: int = 0) -> bytes:
    """Frames for samples: time_us (N,) 0..2^32-1, sensor_id (N,) 0..255, data (N, 7) int16."""
    return _core.encode_imu(time_us, sensor_id, data, first_seq)


def decode(data: bytes | bytearray | memoryview) -> tuple[ImuFrames, ImuStats]:
    """Decode a whole byte string (same code as streaming)."""
    frames, stats = _core.decode_imu(data)
    return ImuFrames.from_dict(frames), ImuStats.from_dict(stats)


def decode_file(path: str | PathLike[str]) -> tuple[ImuFrames, ImuStats]:
    """Decode a raw capture file (the bytes exactly as received)."""
    return decode(Path(path).read_bytes())


class ImuDecoder(TypedDecoder):
    """Streaming decoder: ``feed`` chunks of any size, then ``finish``; chunked feeding gives
    exactly the frames and counters of one ``decode``. No parameters: the format fixes the rules."""

    frames_type = ImuFrames
    stats_type = ImuStats

    def __init__(self) -> None:
        super().__init__(_core.ImuDecoder())
