"""Per wire format: which decoder reads raw.bin and how its frames become table columns.

A recording is decoded by the wire format of its device profile (`meta.wire_format`), so every
reader (live writer, `read_recording`, `kinetrack decode`, chunked iteration) goes through
`WireFormat` and gets the same table:

- `thesis22` (docs/wire-thesis.md): nine unsigned 13-bit fields `raw_0..raw_8` (uint16), the
  512 Hz tick.
- `imu28` (docs/wire-imu.md): seven int16 words `raw_0..raw_6` (int16, exactly as sent), the
  32-bit µs timestamp as `tick` / `tick_unwrapped`, plus `seq` and `sensor_id`.

The calibration reads one count model for both (`crates/kinetrack-core/src/calib/profile.rs`,
`WireLayout`): int16 words are offset-binary counts, `count = word + 32768`; fields the format
does not carry are unmapped and filled with the profile's mid-scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from ..errors import FormatError

CALIB_FIELDS = 9  # width of a count row of the calibration (the thesis packet's data fields)


@dataclass(frozen=True)
class WireFormat:
    name: str
    frame_bytes: int
    words: int  # sample words per frame (raw_0 .. raw_{words-1})
    raw_type: pa.DataType
    count_offset: int  # word + count_offset = the calibration's count
    extra: tuple[tuple[str, pa.DataType], ...] = ()  # per-frame columns besides the common ones

    def decoder(self):
        from .. import _core

        return _core.ThesisDecoder() if self.name == "thesis22" else _core.ImuDecoder()

    def frame_columns(self, frames: dict) -> dict[str, np.ndarray]:
        """Time, clock and position columns of the decoded frames (the common ones + extras)."""
        if self.name == "thesis22":
            tick, unwrapped = frames["tick"], frames["tick_unwrapped"]
        else:
            tick, unwrapped = frames["time_us"], frames["time_us_unwrapped"]
        cols = {
            "time_s": np.asarray(frames["time_s"], dtype=np.float64),
            "tick": np.asarray(tick, dtype=np.int64),
            "tick_unwrapped": np.asarray(unwrapped, dtype=np.int64),
            "byte_offset": np.asarray(frames["byte_offset"], dtype=np.int64),
        }
        for name, _ in self.extra:
            cols[name] = np.asarray(frames[name], dtype=np.int64)
        return cols

    def words_of(self, frames: dict) -> np.ndarray:
        """(N, words) sample words as sent."""
        n = len(frames["time_s"])
        dtype = np.uint16 if self.count_offset == 0 else np.int16
        return np.asarray(frames["data"]).reshape(n, self.words).astype(dtype)

    def counts(self, words: np.ndarray, mid_scale_counts: float) -> np.ndarray:
        """(N, 9) uint16 calibration counts of (N, words) sample words."""
        words = np.asarray(words)
        out = np.full((len(words), CALIB_FIELDS), int(mid_scale_counts), dtype=np.uint16)
        out[:, : self.words] = (words.astype(np.int64) + self.count_offset).astype(np.uint16)
        return out

    def words_from_counts(self, counts: np.ndarray) -> np.ndarray:
        """Inverse of `counts` (what a device with these counts puts on the wire)."""
        c = np.asarray(counts)[:, : self.words].astype(np.int64) - self.count_offset
        return c.astype(np.uint16 if self.count_offset == 0 else np.int16)

    @property
    def unit(self) -> str:
        return "packet" if self.name == "thesis22" else "frame"


WIRE_FORMATS = {
    "thesis22": WireFormat("thesis22", 22, 9, pa.uint16(), 0),
    "imu28": WireFormat("imu28", 28, 7, pa.int16(), 32768, extra=(("seq", pa.int64()), ("sensor_id", pa.int64()))),
}


def wire_format(name: str | None) -> WireFormat:
    """The wire format by name; a recording without one is a thesis22 recording (version 1)."""
    try:
        return WIRE_FORMATS[name or "thesis22"]
    except KeyError:
        raise FormatError(f"unknown wire format {name!r} (known: {', '.join(WIRE_FORMATS)})") from None


def table_counts(samples, wire_name: str | None, mid_scale_counts: float) -> np.ndarray | None:
    """(N, 9) calibration counts from a sample table's raw columns, or None without them."""
    wf = wire_format(wire_name)
    if any(f"raw_{i}" not in samples.column_names for i in range(wf.words)):
        return None
    words = np.column_stack([samples.column(f"raw_{i}").to_numpy() for i in range(wf.words)])
    return wf.counts(words, mid_scale_counts)
