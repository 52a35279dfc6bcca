"""The public API: `import kinetrack as kt` and the example in docs/api.md, run as written;
its outputs checked against what the simulated stream holds (frames sent, the fall)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import kinetrack as kt

DOC = Path(__file__).resolve().parents[1] / "docs" / "api.md"


def doc_example() -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert blocks, "docs/api.md has no python example"
    return blocks[0]


@pytest.mark.slow
def test_the_documented_example_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(doc_example(), str(DOC), "exec"), ns)  # noqa: S102 - our own documentation
    n_frames = len(ns["emission"].send_s)
    # Every frame sent is a row of the recording and a sample of the session.
    assert len(ns["df"]) == n_frames
    assert list(ns["df"].columns) == list(kt.api.FRAME_UNITS)
    assert ns["df"].attrs["meta"]["wire_format"] == "imu28"
    assert ns["end"].qc["frames"] == n_frames
    # The simulated fall is found live (resumed mid-stream) and in the file's report alike.
    assert "fall" in ns["alerts"]
    assert "fall" in [a["rule"] for a in ns["report"]["alerts"]]
    assert ns["tracks"].quat.shape == (n_frames, 4)
    assert np.allclose(np.linalg.norm(ns["tracks"].down_sensor, axis=1), 1.0)
    assert "report.html" in ns["report"]["files"]


def test_public_names():
    for name in ("read", "process", "report", "Session", "SessionSettings", "KinetrackError", "Recording"):
        assert hasattr(kt, name), name
    assert kt.Session is __import__("kinetrack.session", fromlist=["Session"]).Session
    assert issubclass(kt.KinetrackError, ValueError)


def test_read_refuses_what_is_not_a_recording(tmp_path):
    with pytest.raises(ValueError, match="no such recording"):
        kt.read(tmp_path / "missing")
    with pytest.raises(ValueError, match="must be a path"):
        kt.read(None)


@pytest.mark.parametrize(
    "bad, match",
    [
        (lambda t, a, g: (t, np.where(np.arange(len(t))[:, None] == 3, np.nan, a), g), "acc_m_s2 row 3 is not finite"),
        (lambda t, a, g: (np.where(np.arange(len(t)) == 5, np.inf, t), a, g), "time_s row 5 is not finite"),
        (lambda t, a, g: (t, a * 1e300, g), "beyond"),
        (lambda t, a, g: (t, a, (g + 1.0) * 1e3), "wrong units"),
        (lambda t, a, g: (t[::-1], a, g), "backwards"),
        (lambda t, a, g: (t, a[:, :2], g), "shape|must be"),
    ],
)
def test_session_refuses_impossible_samples(bad, match):
    n = 50
    t = np.arange(n) * 0.01
    a = np.tile([0.0, 0.0, 9.81], (n, 1))
    g = np.zeros((n, 3))
    s = kt.Session("modern-imu", kt.SessionSettings())
    with pytest.raises(ValueError, match=match):
        s.feed_samples(*bad(t, a, g))
    # A refused block leaves the session usable.
    out = s.feed_samples(t, a, g)
    assert out.qc["samples_in"] == n


@pytest.mark.parametrize(
    "kw",
    [
        {"placement": "moon"},
        {"orientation": "psychic"},
        {"tz": "Mars/Olympus"},
        {"settle_s": math.nan},
        {"emit_every_s": math.inf},
        {"emit_every_s": 0.0},
        {"upright_axis": (0.0, 0.0, 0.0)},
        {"upright_axis": (0.0, math.nan, 1.0)},
        {"sensor_height_m": -1.0},
        {"acc_range_m_s2": math.inf},
    ],
)
def test_settings_refuse_bad_values(kw):
    with pytest.raises(ValueError):
        kt.SessionSettings(**kw)


def test_naive_start_is_refused():
    from datetime import datetime

    with pytest.raises(ValueError, match="time-zone-aware"):
        kt.SessionSettings(start_utc=datetime(2026, 1, 1))


def test_report_refuses_a_non_finite_axis(tmp_path):
    with pytest.raises(ValueError, match="upright_axis"):
        kt.report(tmp_path, tmp_path / "out", upright_axis=(0, math.nan, 1))
