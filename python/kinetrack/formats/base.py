"""`WireFormat`: one registry entry — how a format's frames are decoded, become table columns
and calibration counts, are counted in QC, are produced by the simulator and sent by the
emulator."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa

CALIB_FIELDS = 9  # width of a count row of the calibration (the thesis packet's data fields)


@dataclass(frozen=True)
class WireFormat:
    name: str
    #: Bytes on the wire per sample (one frame; for wt901 the acc + gyr + angle packets).
    frame_bytes: int
    #: Sample words per frame (table columns raw_0 .. raw_{words-1}).
    words: int
    raw_type: pa.DataType
    #: word + count_offset = the calibration's count (offset binary for int16 words).
    count_offset: int
    #: What one frame is called in messages ("packet", "frame", "sample").
    unit: str
    #: Keys of the decoder's frames dict holding the device clock as sent and unwrapped.
    clock_key: str
    clock_unwrapped_key: str
    #: Bits of the device clock (its wrap modulus is 2**clock_bits); None: it never wraps.
    clock_bits: int | None
    #: When the device latches its clock: at "send" (thesis) or at the "sample" instant.
    latched_at: str
    #: The decoder's statistics (QC counters) by name, in report order.
    qc_counters: tuple[str, ...]
    #: profile (a `Profile`, a profile dict, or None for the format's defaults) → core decoder.
    make_decoder: Callable[[Any], Any]
    #: `source.emulator.Emission` → the bytes the device sends.
    encode: Callable[[Any], bytes]
    #: The device profile shipped for this format.
    default_profile: str
    #: The simulator numbers frames with a 16-bit sequence counter (carried on the wire).
    sequence_counter: bool = False
    #: Per-frame columns besides the common ones: (name, type), taken from the frames dict.
    extra: tuple[tuple[str, pa.DataType], ...] = ()
    #: A device that sends its own attitude: true quaternions (N, 4) → the words it sends.
    attitude_words: Callable[[np.ndarray], np.ndarray] | None = None

    def decoder(self, profile=None):
        """The core streaming decoder for a stream of this format (settings from `profile`)."""
        return self.make_decoder(profile)

    @property
    def tick_modulus(self) -> int | None:
        return None if self.clock_bits is None else 1 << self.clock_bits

    def frame_columns(self, frames: dict) -> dict[str, np.ndarray]:
        """Time, clock and position columns of the decoded frames (the common ones + extras)."""
        cols = {
            "time_s": np.asarray(frames["time_s"], dtype=np.float64),
            "tick": np.asarray(frames[self.clock_key], dtype=np.int64),
            "tick_unwrapped": np.asarray(frames[self.clock_unwrapped_key], dtype=np.int64),
            "byte_offset": np.asarray(frames["byte_offset"], dtype=np.int64),
        }
        for name, _ in self.extra:
            cols[name] = np.asarray(frames[name], dtype=np.int64)
        return cols

    @property
    def word_dtype(self) -> type:
        return np.uint16 if self.count_offset == 0 else np.int16

    def words_of(self, frames: dict) -> np.ndarray:
        """(N, words) sample words as sent."""
        n = len(frames["time_s"])
        return np.asarray(frames["data"]).reshape(n, self.words).astype(self.word_dtype)

    def counts(self, words: np.ndarray, mid_scale_counts: float) -> np.ndarray:
        """(N, 9) uint16 calibration counts of (N, words) sample words."""
        words = np.asarray(words)
        out = np.full((len(words), CALIB_FIELDS), int(mid_scale_counts), dtype=np.uint16)
        out[:, : self.words] = (words.astype(np.int64) + self.count_offset).astype(np.uint16)
        return out

    def words_from_counts(self, counts: np.ndarray) -> np.ndarray:
        """Inverse of `counts` (what a device with these counts puts on the wire)."""
        c = np.asarray(counts)[:, : self.words].astype(np.int64) - self.count_offset
        return c.astype(self.word_dtype)

    def time_s_of_ticks(self, ticks_unwrapped: np.ndarray, tick_hz: float) -> np.ndarray:
        """Device time of unwrapped clock values, as the decoder computes it."""
        return np.asarray(ticks_unwrapped, dtype=np.float64) / float(tick_hz)


def profile_value(profile, key: str, default):
    """A top-level field of a `Profile` or profile dict (None: the default)."""
    if profile is None:
        return default
    try:
        return profile[key]
    except (KeyError, TypeError):
        return default
