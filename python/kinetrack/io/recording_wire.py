"""Per wire format: which decoder reads raw.bin and how its frames become table columns.

A recording is decoded by the wire format of its device profile (`meta.wire_format`), so every
reader (live writer, `read_recording`, `kinetrack decode`, chunked iteration) goes through the
format's registry entry (`kinetrack.formats`) and gets the same table: the format's sample
words `raw_0..raw_{words-1}`, its clock as `tick` / `tick_unwrapped`, its extra columns.

The calibration reads one count model for every format (`crates/kinetrack-core/src/calib/profile.rs`,
`WireLayout`): int16 words are offset-binary counts, `count = word + 32768`; fields the format
does not carry are unmapped and filled with the profile's mid-scale.
"""

from __future__ import annotations

import numpy as np

from ..formats import CALIB_FIELDS, DEFAULT_FORMAT, FORMATS, WireFormat, wire_format

WIRE_FORMATS = FORMATS

__all__ = ["CALIB_FIELDS", "DEFAULT_FORMAT", "WIRE_FORMATS", "WireFormat", "table_counts", "wire_format"]


def table_counts(samples, wire_name: str | None, mid_scale_counts: float) -> np.ndarray | None:
    """(N, 9) calibration counts from a sample table's raw columns, or None without them."""
    wf = wire_format(wire_name)
    if any(f"raw_{i}" not in samples.column_names for i in range(wf.words)):
        return None
    words = np.column_stack([samples.column(f"raw_{i}").to_numpy() for i in range(wf.words)])
    return wf.counts(words, mid_scale_counts)
