"""End to end with the WitMotion WT901 protocol: `kinetrack emulate --device wt901` (the format's
default profile) on a real pty with bit flips on the line → `kinetrack record --profile
witmotion-wt901` → `kinetrack process --truth` (all real processes). The recorded bytes are the
simulator's samples as the datasheet lays them out (`tests/test_wire_wt901.py` checks that
encoder against the layout) with the logged flips; the table is exactly the samples no flip
touched, each at its true sample index (a damaged packet costs its sample, not the clock); the
estimated orientation matches the simulator's truth.

The emulated receive buffer is made large (`overrun=`): on a loaded machine the recorder can take
longer to start than 4095 bytes last at 3.3 kB/s, and a lost run of whole cycles would shift
the sample index (docs/wire-wt901.md) — that is the device's property, not what this tests."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kinetrack.formats import wt901 as fmt
from kinetrack.io.recording import read_recording
from kinetrack.sim import simulate
from kinetrack.source.faults import expected_received

pytestmark = pytest.mark.slow  # real processes streaming for seconds

PROFILE = "witmotion-wt901"


def kinetrack(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "kinetrack", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def sent(scenario: str, seed: int, duration_s: float):
    s = simulate(scenario, device=PROFILE, seed=seed)
    t = np.asarray(s.send_time_s)
    n = int(np.searchsorted(t - t[0], duration_s, side="left"))
    return s.words[:n], s.angle[:n]


def test_emulated_wt901_is_recorded_and_processed(tmp_path: Path) -> None:
    link, truth, out = tmp_path / "dev", tmp_path / "truth", tmp_path / "rec"
    emu = kinetrack(
        "emulate", "--device", "wt901", "--scenario", "walking", "--seed", "5", "--duration", "6", "--speed", "1.0",
        "--link", str(link), "--truth", str(truth), "--wait-reader", "--faults", "overrun=1000000,flip=0.01,seed=3",
    )  # fmt: skip
    if not emu.stdout.readline().strip():
        raise AssertionError(emu.stderr.read())
    rec = kinetrack("record", "--port", str(link), "--profile", PROFILE, "-o", str(out))
    assert emu.wait(timeout=90) == 0, emu.stderr.read()
    rec.send_signal(signal.SIGTERM)
    _, err = rec.communicate(timeout=30)
    assert rec.returncode == 0, err
    assert "Traceback" not in err

    words, angle = sent("walking", 5, 6.0)
    clean = fmt.encode_samples(words, angle)
    log = json.loads((truth / "faults.json").read_text())
    assert log["events"] and all(e["kind"] == "flip" for e in log["events"]), log["counts"]
    raw = (out / "raw.bin").read_bytes()
    assert raw == expected_received(clean, log["events"])
    hit = {e["offset"] // 33 for e in log["events"]}
    intact = np.array(sorted(set(range(len(words))) - hit))
    r = read_recording(out)
    assert r.finalised and r.meta["wire_format"] == "wt901" and r.meta["device"] == PROFILE
    np.testing.assert_array_equal(r.column("tick"), intact)  # each at its true index
    np.testing.assert_array_equal(r.words, words[intact])
    qc = r.meta["qc"]
    # a flip in a header or type byte makes no candidate, so no checksum error, but is skipped
    assert qc["frames"] == len(intact) and 1 <= qc["checksum_errors"] <= len(hit)
    assert qc["incomplete_samples"] == len(hit)
    assert qc["bytes_in"] == len(raw) == 11 * qc["packets"] + qc["bytes_skipped"] + qc["pending_bytes"]
    info = json.loads((truth / "emulator.json").read_text())
    assert info["frames"] == len(words) and info["bytes_written"] == qc["bytes_in"]

    proc = kinetrack("process", str(out), "--orientation", "kinetrack", "--truth", str(truth))
    stdout, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    result = json.loads((out / "qc.json").read_text())
    inc = result["inclination_error"]
    # the causal filter on a 100 Hz, 16-bit, ±16 g device walking: a few degrees at most
    assert inc["samples"] == len(intact) and inc["rmse_deg"] < 5.0, inc
