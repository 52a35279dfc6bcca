"""kt.read opens research device files as well as recording directories; the Session refuses
datetimes given as time (they would read as nanoseconds since 1970)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import kinetrack as kt
from kinetrack.errors import KinetrackError


def test_read_opens_a_device_file_like_a_recording(data_root):
    path = data_root / "device-files" / "ax6_sample.cwa"
    if not path.exists():
        pytest.skip(f"{path} not found")
    ref = json.loads(path.with_name(path.name + ".reference.json").read_text())["consensus"]
    rec = kt.read(path)
    df = rec.to_pandas()
    assert len(df) == ref["sample_count"]
    t, acc, gyr = rec.arrays()
    assert acc.shape == (ref["sample_count"], 3) and gyr is not None and gyr.shape == acc.shape
    # At rest or moving slowly, the mean specific force is about one g.
    assert 0.5 * 9.81 < float(np.median(np.linalg.norm(acc, axis=1))) < 1.5 * 9.81


@pytest.mark.parametrize(
    "make",
    [
        lambda idx: idx,
        lambda idx: idx.tz_localize(None),
        lambda idx: idx.to_numpy(),
        lambda idx: pd.Series(idx),
        lambda idx: list(idx.to_pydatetime()),
    ],
    ids=["tz-aware index", "naive index", "object array", "series", "datetime list"],
)
def test_session_refuses_datetimes_as_time(make):
    n = 50
    idx = pd.date_range("2026-03-29 00:00", periods=n, freq="10ms", tz="Europe/Berlin")
    s = kt.Session(profile="modern-imu", settings=kt.SessionSettings(placement="lower_back"))
    acc = np.tile([0.0, 0.0, 9.81], (n, 1))
    with pytest.raises(KinetrackError, match="not datetimes"):
        s.feed_samples(make(idx), acc, np.zeros((n, 3)))
    # Seconds are taken as they are.
    s.feed_samples(np.arange(n) * 0.01, acc, np.zeros((n, 3)))
