"""End to end with the framed format: `kinetrack emulate --device modern-imu` on a real pty →
`kinetrack record --profile modern-imu` (both real processes) → the recording, checked against
the simulator's frames encoded by the independent oracle, and bit flips against the fault log."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kinetrack.io.recording import read_recording
from kinetrack.sim import simulate
from kinetrack.source.faults import expected_received
from test_imu_stream_recording import oracle_encode

pytestmark = pytest.mark.slow  # real processes streaming for seconds

# 200 frames/s × 28 bytes is 8.5× the thesis device's byte rate: in real time (5.6 kB/s) a
# recorder that is still starting up stays inside the 4095-byte receive buffer, so no overrun
# (the fault log would name one, and the tests below require a log of flips only).

DEVICE = "modern-imu"


def sent_frames(scenario: str, seed: int, duration_s: float):
    s = simulate(scenario, device=DEVICE, seed=seed)
    t = np.asarray(s.send_time_s)
    n = int(np.searchsorted(t - t[0], duration_s, side="left"))
    return s.ticks[:n], s.seq[:n], s.words[:n]


def kinetrack(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "kinetrack", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def emulate_and_record(tmp: Path, *args: str) -> tuple[Path, str]:
    link = tmp / "dev"
    emu = kinetrack(
        "emulate", "--device", DEVICE, "--link", str(link), "--truth", str(tmp / "truth"), "--wait-reader", *args
    )
    if not emu.stdout.readline().strip():
        raise AssertionError(emu.stderr.read())
    out = tmp / "rec"
    rec = kinetrack("record", "--port", str(link), "--profile", DEVICE, "-o", str(out))
    assert emu.wait(timeout=90) == 0, emu.stderr.read()
    rec.send_signal(signal.SIGTERM)
    _, err = rec.communicate(timeout=30)
    assert rec.returncode == 0, err
    assert "Traceback" not in err
    return out, err


def test_emulated_modern_imu_is_recorded_exactly(tmp_path):
    ticks, seq, words = sent_frames("walking", 4, 5.0)
    out, err = emulate_and_record(tmp_path, "--scenario", "walking", "--seed", "4", "--duration", "5", "--speed", "1.0")
    assert (out / "raw.bin").read_bytes() == oracle_encode(ticks, seq, 0, words)
    r = read_recording(out)
    assert r.finalised and r.meta["wire_format"] == "imu28" and r.meta["device"] == DEVICE
    np.testing.assert_array_equal(r.words, words)
    np.testing.assert_array_equal(r.column("seq"), seq)
    np.testing.assert_array_equal(r.column("tick"), ticks.astype(np.int64))
    np.testing.assert_array_equal(r.column("time_s"), ticks.astype(np.int64) / 1e6)
    qc = r.meta["qc"]
    assert qc["frames"] == len(ticks)
    assert qc["crc_errors"] == 0 and qc["lost_frames"] == 0 and qc["bytes_skipped"] == 0
    # what the emulator says it sent is what was recorded
    info = json.loads((tmp_path / "truth" / "emulator.json").read_text())
    assert info["frames"] == len(ticks) and info["bytes_written"] == qc["bytes_in"]


def test_flips_and_drops_on_the_link_are_accounted_for_by_crc_and_sequence(tmp_path):
    ticks, seq, words = sent_frames("walking", 0, 6.0)
    out, _ = emulate_and_record(
        tmp_path, "--scenario", "walking", "--duration", "6", "--speed", "1.0", "--faults", "flip=0.03,drop=0.01,seed=5"
    )
    log = json.loads((tmp_path / "truth" / "faults.json").read_text())
    flips = [e for e in log["events"] if e["kind"] == "flip"]
    drops = [e for e in log["events"] if e["kind"] == "drop"]
    assert flips and drops and len(flips) + len(drops) == len(log["events"])  # nothing else happened
    raw = (out / "raw.bin").read_bytes()
    assert raw == expected_received(oracle_encode(ticks, seq, 0, words), log["events"])
    r = read_recording(out)
    qc = r.meta["qc"]
    damaged = {e["frame"] for e in flips + drops}
    intact = np.array(sorted(set(range(len(ticks))) - damaged))
    # the table is exactly the undamaged frames; every damaged one is missing and counted
    np.testing.assert_array_equal(r.column("seq"), seq[intact])
    np.testing.assert_array_equal(r.words, words[intact])
    tail = len(ticks) - 1 in damaged  # a loss at the very end has no successor to reveal it
    assert qc["lost_frames"] == len(damaged) - int(tail)
    covered = sum(1 for e in flips if e["offset"] % 28 >= 2)
    assert covered <= qc["crc_errors"] + qc["bad_lengths"] <= 2 * len(log["events"])
    assert qc["bytes_in"] == len(raw) == 28 * qc["frames"] + qc["bytes_skipped"] + qc["pending_bytes"]
