"""The decoded, calibrated sample table of a recording (samples.parquet), built in chunks.

One row per packet: device time and ticks, where the packet starts in raw.bin, the nine raw
fields, and the calibrated SI values of the device profile, with its per-field clipping flags.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

DATA_FIELDS = 9
AXES = ("x", "y", "z")
FRAME_COLUMNS = ("time_s", "tick", "tick_unwrapped", "byte_offset")


def _schema_fields(n_clip: int) -> list[pa.Field]:
    fields = [pa.field("time_s", pa.float64()), pa.field("tick", pa.int64()),
              pa.field("tick_unwrapped", pa.int64()), pa.field("byte_offset", pa.int64())]
    fields += [pa.field(f"raw_{i}", pa.uint16()) for i in range(DATA_FIELDS)]
    fields += [pa.field(f"acc_{a}_m_s2", pa.float64()) for a in AXES]
    fields += [pa.field(f"gyr_{a}_rad_s", pa.float64()) for a in AXES]
    fields += [pa.field(f"temp_{a}_c", pa.float64()) for a in AXES]
    fields += [pa.field(f"clipped_{i}", pa.bool_()) for i in range(n_clip)]
    return fields


def schema(metadata: dict[str, str] | None = None, n_clip: int = DATA_FIELDS) -> pa.Schema:
    return pa.schema(_schema_fields(n_clip), metadata=metadata)


def samples_table(frames: dict, profile, metadata: dict[str, str] | None = None) -> pa.Table:
    """Frames dict from the decoder + the profile's calibration → one table chunk."""
    n = len(frames["time_s"])
    data = np.asarray(frames["data"], dtype=np.uint16).reshape(n, DATA_FIELDS)
    cols: dict[str, np.ndarray] = {
        "time_s": np.asarray(frames["time_s"], dtype=np.float64),
        "tick": np.asarray(frames["tick"], dtype=np.int64),
        "tick_unwrapped": np.asarray(frames["tick_unwrapped"], dtype=np.int64),
        "byte_offset": np.asarray(frames["byte_offset"], dtype=np.int64),
    }
    for i in range(DATA_FIELDS):
        cols[f"raw_{i}"] = data[:, i]
    if n:
        cal = profile.apply(data)
        acc, gyr, temp = (np.asarray(x, dtype=np.float64).reshape(n, 3)
                          for x in (cal.acc_m_s2, cal.gyr_rad_s, cal.temp_c))
        clipped = np.asarray(cal.clipped, dtype=bool).reshape(n, -1)
    else:
        acc = gyr = temp = np.zeros((0, 3))
        clipped = np.zeros((0, DATA_FIELDS), dtype=bool)
    for j, a in enumerate(AXES):
        cols[f"acc_{a}_m_s2"] = acc[:, j]
        cols[f"gyr_{a}_rad_s"] = gyr[:, j]
        cols[f"temp_{a}_c"] = temp[:, j]
    for i in range(clipped.shape[1]):
        cols[f"clipped_{i}"] = clipped[:, i]
    return pa.Table.from_pydict(cols, schema=schema(metadata, clipped.shape[1]))


class TableSink:
    """Appends chunks to a parquet file as row groups; memory stays at one chunk."""

    def __init__(self, path: Path, metadata: dict[str, str] | None = None):
        self.path = path
        self.metadata = metadata
        self.rows = 0
        self._writer: pq.ParquetWriter | None = None

    def write(self, table: pa.Table) -> None:
        if self._writer is None:
            self._writer = pq.ParquetWriter(self.path, table.schema, compression="zstd")
        if table.num_rows:
            self._writer.write_table(table)
            self.rows += table.num_rows

    def close(self) -> None:
        if self._writer is None:  # no rows at all: still a valid, empty table
            self._writer = pq.ParquetWriter(self.path, schema(self.metadata), compression="zstd")
        self._writer.close()
