"""The silent-change rate of each wire format under single-bit flips, at the decoder: a flip is
*silent* when the decoded samples differ from the undamaged ones and no decoder counter moved.
The thesis packet has no checksum (only the sync word and the 13-bit limit), imu28 has a CRC-16;
the rates go to the suite's tally and docs/reliability.md."""

from __future__ import annotations

import random

import numpy as np
import pytest

from faults_tally import record
from test_faults_cli import encoded

FLIPS = 300


def decode(fmt: str, data: bytes):
    from kinetrack import wire, wire_imu

    frames, stats = (wire.decode if fmt == "thesis22" else wire_imu.decode)(data)
    d = stats.as_dict() if hasattr(stats, "as_dict") else dict(vars(stats))
    d.pop("bytes_in", None)
    cols = ("tick", "tick_unwrapped", "data") if fmt == "thesis22" else ("time_us", "time_us_unwrapped", "data")
    return [np.asarray(getattr(frames, c)) for c in cols], d


@pytest.mark.parametrize("fmt", ["thesis22", "imu28"])
def test_silent_change_rate_under_single_bit_flips(fmt):
    data = encoded(fmt)
    clean_cols, clean_stats = decode(fmt, data)
    rnd = random.Random(f"silent-{fmt}")
    silent = detected = 0
    for _ in range(FLIPS):
        b = bytearray(data)
        b[rnd.randrange(len(b))] ^= 1 << rnd.randrange(8)
        cols, stats = decode(fmt, bytes(b))
        changed = any(c.shape != k.shape or not np.array_equal(c, k) for c, k in zip(cols, clean_cols))
        if stats != clean_stats:
            detected += 1
            record(f"single-bit flip at the decoder ({fmt})", "damage_reported")
        elif changed:
            silent += 1
            record(f"single-bit flip at the decoder ({fmt})", "silent_wrong")
        else:
            record(f"single-bit flip at the decoder ({fmt})", "handled")
        # whatever the flip, time still only moves forward (one flip costs samples, not order)
        assert np.all(np.diff(cols[1]) > 0)
    if fmt == "imu28":
        assert silent == 0  # the CRC sees every single-bit flip
    else:
        assert silent > 0  # no checksum: most flips land in data bits and decode as other values
