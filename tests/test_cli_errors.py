"""Bad input to emulate / record / decode: one line on stderr naming the problem, exit code ≠ 0,
no traceback, and nothing already recorded is lost."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kinetrack.calibrate import load_profile
from kinetrack.io.recording_writer import RecordingWriter


def run(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "kinetrack", *args], capture_output=True, text=True, timeout=timeout)


def assert_one_line_error(p: subprocess.CompletedProcess, *needles: str) -> str:
    assert p.returncode != 0
    assert "Traceback" not in p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def snapshot(path: Path) -> dict[str, bytes]:
    return {f.name: f.read_bytes() for f in sorted(path.iterdir())}


@pytest.fixture()
def recording(tmp_path) -> Path:
    a = np.empty((100, 11), dtype=">u2")
    a[:, 0] = np.arange(100) * 17
    a[:, 1:10] = 4096
    a[:, 10] = 0xFFFF
    path = tmp_path / "rec"
    w = RecordingWriter(path, load_profile("thesis-nelson2005"), port="test://")
    w.write(a.tobytes())
    w.finalise()
    return path


def test_record_from_a_port_that_does_not_exist(tmp_path):
    out = tmp_path / "rec"
    p = run("record", "--port", "/dev/ttyNOPE9", "-o", str(out))
    assert_one_line_error(p, "/dev/ttyNOPE9", "does not exist")
    assert not out.exists()


def test_record_from_an_unreachable_url(tmp_path):
    out = tmp_path / "rec"
    p = run("record", "--port", "socket://127.0.0.1:1", "-o", str(out))
    assert_one_line_error(p, "socket://127.0.0.1:1")
    assert not out.exists()


def test_record_with_an_unknown_profile(tmp_path):
    out = tmp_path / "rec"
    p = run("record", "--port", "loop://", "-o", str(out), "--profile", "no-such-device")
    assert_one_line_error(p, "no-such-device")
    assert not out.exists()


def test_record_never_overwrites_a_recording(recording):
    before = snapshot(recording)
    p = run("record", "--port", "loop://", "-o", str(recording), "--duration", "1")
    assert_one_line_error(p, str(recording), "not empty")
    assert snapshot(recording) == before


def test_decode_a_truncated_raw_file(recording):
    raw = recording / "raw.bin"
    raw.write_bytes(raw.read_bytes()[:500])
    before = snapshot(recording)
    p = run("decode", str(recording))
    assert_one_line_error(p, "raw.bin is truncated")
    assert snapshot(recording) == before


def test_decode_a_garbage_directory(tmp_path):
    (tmp_path / "junk.txt").write_text("not a recording")
    p = run("decode", str(tmp_path))
    assert_one_line_error(p, "not a kinetrack recording")
    assert snapshot(tmp_path) == {"junk.txt": b"not a recording"}


def test_decode_a_missing_directory(tmp_path):
    p = run("decode", str(tmp_path / "nope"))
    assert_one_line_error(p, "does not exist")


def test_decode_an_unknown_version(recording):
    meta = json.loads((recording / "meta.json").read_text())
    (recording / "meta.json").write_text(json.dumps({**meta, "version": 7}))
    before = snapshot(recording)
    p = run("decode", str(recording))
    assert_one_line_error(p, "unknown kinetrack-recording version 7")
    assert snapshot(recording) == before


def test_decode_into_a_missing_directory(recording):
    before = snapshot(recording)
    p = run("decode", str(recording), "-o", str(recording / "no" / "such" / "x.parquet"))
    assert_one_line_error(p, "does not exist")
    assert snapshot(recording) == before


def test_emulate_rejects_bad_faults_and_scenarios():
    assert_one_line_error(run("emulate", "--scenario", "rest", "--faults", "drop=7"), "drop=7")
    assert_one_line_error(run("emulate", "--scenario", "moonwalk"), "moonwalk")
    assert_one_line_error(run("emulate", "--scenario", "rest", "--speed", "0"), "--speed")


def test_help_of_each_command():
    for cmd in ("emulate", "record", "decode"):
        p = run(cmd, "--help")
        assert p.returncode == 0 and "usage: kinetrack " + cmd in p.stdout
