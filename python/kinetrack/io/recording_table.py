"""The decoded, calibrated sample table of a recording (samples.parquet), built in chunks.

One row per frame: device time and clock, where the frame starts in raw.bin, the raw sample words
of its wire format (`recording_wire.py`), and the calibrated SI values of the device profile,
with its per-field clipping flags. The SI columns are the same for every wire format.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .recording_wire import WireFormat, wire_format

DATA_FIELDS = 9
AXES = ("x", "y", "z")
FRAME_COLUMNS = ("time_s", "tick", "tick_unwrapped", "byte_offset")


def _schema_fields(wf: WireFormat) -> list[pa.Field]:
    fields = [
        pa.field("time_s", pa.float64()),
        pa.field("tick", pa.int64()),
        pa.field("tick_unwrapped", pa.int64()),
        pa.field("byte_offset", pa.int64()),
    ]
    fields += [pa.field(name, t) for name, t in wf.extra]
    fields += [pa.field(f"raw_{i}", wf.raw_type) for i in range(wf.words)]
    fields += [pa.field(f"acc_{a}_m_s2", pa.float64()) for a in AXES]
    fields += [pa.field(f"gyr_{a}_rad_s", pa.float64()) for a in AXES]
    fields += [pa.field(f"temp_{a}_c", pa.float64()) for a in AXES]
    fields += [pa.field(f"clipped_{i}", pa.bool_()) for i in range(wf.words)]
    return fields


def schema(metadata: dict[str, str] | None = None, wire: str | None = None) -> pa.Schema:
    return pa.schema(_schema_fields(wire_format(wire)), metadata=metadata)


def samples_table(frames: dict, profile, metadata: dict[str, str] | None = None) -> pa.Table:
    """Frames dict from the profile's decoder + the profile's calibration → one table chunk."""
    wf = wire_format(profile.wire_format)
    n = len(frames["time_s"])
    cols: dict[str, np.ndarray] = wf.frame_columns(frames)
    words = wf.words_of(frames)
    for i in range(wf.words):
        cols[f"raw_{i}"] = words[:, i]
    if n:
        cal = profile.apply(wf.counts(words, profile["adc"]["mid_scale_counts"]))
        acc, gyr, temp = (
            np.asarray(x, dtype=np.float64).reshape(n, 3) for x in (cal.acc_m_s2, cal.gyr_rad_s, cal.temp_c)
        )
        clipped = np.asarray(cal.clipped, dtype=bool).reshape(n, -1)
    else:
        acc = gyr = temp = np.zeros((0, 3))
        clipped = np.zeros((0, DATA_FIELDS), dtype=bool)
    for j, a in enumerate(AXES):
        cols[f"acc_{a}_m_s2"] = acc[:, j]
        cols[f"gyr_{a}_rad_s"] = gyr[:, j]
        cols[f"temp_{a}_c"] = temp[:, j]
    for i in range(wf.words):
        cols[f"clipped_{i}"] = clipped[:, i]
    return pa.Table.from_pydict(cols, schema=schema(metadata, wf.name))


# Every data page carries a CRC (verified on read: `READ_OPTIONS`), so a flipped bit in a table
# is an error, never a silently different value.
WRITE_OPTIONS = {"compression": "zstd", "write_page_checksum": True}
READ_OPTIONS = {"page_checksum_verification": True}


class TableSink:
    """Appends chunks to a parquet file as row groups; memory stays at one chunk."""

    def __init__(self, path: Path, metadata: dict[str, str] | None = None, wire: str | None = None):
        self.path = path
        self.metadata = metadata
        self.wire = wire
        self.rows = 0
        self._writer: pq.ParquetWriter | None = None

    def write(self, table: pa.Table) -> None:
        if self._writer is None:
            self._writer = pq.ParquetWriter(self.path, table.schema, **WRITE_OPTIONS)
        if table.num_rows:
            self._writer.write_table(table)
            self.rows += table.num_rows

    def close(self) -> None:
        if self._writer is None:  # no rows at all: still a valid, empty table
            self._writer = pq.ParquetWriter(self.path, schema(self.metadata, self.wire), **WRITE_OPTIONS)
        self._writer.close()
