"""The thesis 22-byte packet (Nelson 2005, Table 5.1): typed wrapper of the Rust codec.

Eleven big-endian u16 words: the 512 Hz tick, nine 13-bit data fields (``DATA_FIELDS``), the sync
word 0xFFFF. Encoding, decoding, resynchronisation, tick unwrapping and loss accounting all run in
``kinetrack._core`` (``crates/kinetrack-core/src/wire/thesis``); this module only gives the results
types. The rules are in ``docs/wire-thesis.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from .wire_types import Counters, FrameColumns, TypedDecoder

FRAME_LEN: int = _core.THESIS_FRAME_LEN  # 22 bytes
SYNC: int = _core.THESIS_SYNC  # 0xFFFF
DATA_MAX: int = _core.THESIS_DATA_MAX  # 0x1FFF, 13-bit fields
TICK_HZ: float = _core.THESIS_TICK_HZ  # 512 Hz
#: Data fields in packet order (Table 5.1); column k of ``Frames.data`` is ``DATA_FIELDS[k]``.
DATA_FIELDS: tuple[str, ...] = _core.THESIS_DATA_FIELDS


@dataclass(frozen=True, eq=False)  # arrays: compare fields with numpy, not ==
class Frames(FrameColumns):
    """Decoded packets, one row per frame."""

    tick: npt.NDArray[np.int64]  # (N,) raw 16-bit tick as sent
    tick_unwrapped: npt.NDArray[np.int64]  # (N,) continuous across wraps
    time_s: npt.NDArray[np.float64]  # (N,) tick_unwrapped / 512
    data: npt.NDArray[np.uint16]  # (N, 9) counts, columns DATA_FIELDS
    byte_offset: npt.NDArray[np.int64]  # (N,) stream position of each frame's first byte

    @classmethod
    def empty(cls) -> Frames:
        return cls(
            tick=np.zeros(0, np.int64),
            tick_unwrapped=np.zeros(0, np.int64),
            time_s=np.zeros(0, np.float64),
            data=np.zeros((0, 9), np.uint16),
            byte_offset=np.zeros(0, np.int64),
        )

    def field(self, name: str) -> npt.NDArray[np.uint16]:
        """One data column by name (see ``DATA_FIELDS``)."""
        try:
            return self.data[:, DATA_FIELDS.index(name)]
        except ValueError:
            raise KeyError(f"unknown data field {name!r}; known: {', '.join(DATA_FIELDS)}") from None


@dataclass(frozen=True)
class DecoderStats(Counters):
    """Counters of a decode; ``bytes_in == 22 * frames + bytes_skipped + pending_bytes``."""

    bytes_in: int
    frames: int
    framing_errors: int  # resynchronisations (runs of skipped bytes)
    bytes_skipped: int  # bytes in no frame, truncated tail included
    bytes_truncated: int  # bytes left at finish, too few for a frame
    tick_wraps: int
    gaps: int  # intervals clearly longer than typical (a frame or more lost)
    missing_frames: int  # estimated frames lost in those gaps
    duplicate_ticks: int
    tick_outliers: int  # damaged ticks detected by their neighbours (time repaired, not shifted)
    pending_bytes: int  # waiting for more input (0 after finish)
    frames_dropped: int  # framed but dropped: time not after the previous frame's (bytes skipped)


def encode(ticks: npt.ArrayLike, data: npt.ArrayLike) -> bytes:
    """Packets for samples: ticks (N,) 0..65535, data (N, 9) 0..8191, both integer arrays."""
    return _core.encode_thesis(ticks, data)


def decode(data: bytes | bytearray | memoryview, **params: Any) -> tuple[Frames, DecoderStats]:
    """Decode a whole byte string (same code as streaming; ``params`` as for ThesisDecoder)."""
    frames, stats = _core.decode_thesis(data, **params)
    return Frames.from_dict(frames), DecoderStats.from_dict(stats)


def decode_file(path: str | PathLike[str], **params: Any) -> tuple[Frames, DecoderStats]:
    """Decode a raw capture file (the bytes exactly as received)."""
    return decode(Path(path).read_bytes(), **params)


class ThesisDecoder(TypedDecoder):
    """Streaming decoder: ``feed`` chunks of any size, then ``finish``. Chunked feeding gives
    exactly the frames and counters of one ``decode`` over the whole stream.

    Parameters (keyword): ``gap_factor`` (default 1.5: an interval longer than this many typical
    intervals is a gap), ``gap_warmup_intervals`` (default 4).
    """

    frames_type = Frames
    stats_type = DecoderStats

    def __init__(self, **params: Any) -> None:
        super().__init__(_core.ThesisDecoder(**params))

    def params(self) -> dict[str, Any]:
        return self._inner.params()
