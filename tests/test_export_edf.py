"""EDF+ export read back with pyedflib: signals within the 16-bit quantisation, the start
time, gaps and events as annotations, a non-ASCII / markup name kept to ASCII."""

from __future__ import annotations

from datetime import datetime, timezone

import numpy as np
import pytest

pyedflib = pytest.importorskip("pyedflib")

from kinetrack.errors import KinetrackError  # noqa: E402
from kinetrack.export.edf import write_edf  # noqa: E402


def test_edf_round_trip(tmp_path):
    rate = 50.0
    t = np.arange(0, 30, 1 / rate)
    t = np.concatenate([t, 40.0 + np.arange(0, 10, 1 / rate)])  # a 10-s gap
    acc = np.column_stack([np.sin(t), np.cos(t), 9.81 + 0.1 * np.sin(3 * t)])
    gyr = np.column_stack([0.1 * t / 50, -0.2 * np.ones_like(t), np.sin(2 * t)])
    start = datetime(2026, 3, 2, 7, 30, tzinfo=timezone.utc)
    p = write_edf(
        tmp_path / "r.edf", t, acc, gyr, start, patient="Zoë <script>", annotations=[{"time_s": 12.5, "kind": "fall"}]
    )
    with pyedflib.EdfReader(str(p)) as f:
        assert f.signals_in_file == 6
        assert f.getSampleFrequency(0) == rate
        assert f.getStartdatetime() == datetime(2026, 3, 2, 7, 30)
        assert f.getPhysicalDimension(0) == "m/s2" and f.getPhysicalDimension(3) == "rad/s"
        z = f.readSignal(2)
        keep = t < 30
        q = (f.getPhysicalMaximum(2) - f.getPhysicalMinimum(2)) / 65535
        assert np.max(np.abs(z[: keep.sum()] - acc[keep, 2])) <= 2 * q
        onsets, durations, texts = f.readAnnotations()
        assert "fall" in list(texts) and "no data" in list(texts)
        i = list(texts).index("no data")
        assert onsets[i] == pytest.approx(29.98, abs=0.01) and durations[i] == pytest.approx(10.02, abs=0.01)
        assert f.getPatientName().startswith("Zo? <script>")  # ASCII, verbatim (EDF is not HTML; "_" reads back as " ")


def test_edf_refuses_bad_time(tmp_path):
    with pytest.raises(KinetrackError, match="increasing"):
        write_edf(tmp_path / "x.edf", np.array([0.0, 0.0, 1.0]), np.zeros((3, 3)), np.zeros((3, 3)))
