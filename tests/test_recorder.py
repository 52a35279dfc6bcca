"""`kinetrack record` end to end: emulator on a real pty → recorder subprocess → recording,
checked against the simulator's packets (frames byte for byte, counters) and the fault log."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from kinetrack.io.recording import read_events, read_recording
from kinetrack.source.emulator import FRAME_BYTES, schedule
from kinetrack.source.faults import expected_received

pytestmark = pytest.mark.slow  # each test runs real processes for a few seconds

from thesis_stream_oracle import DEVICE, oracle_encode, sent_packets


def kinetrack(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "kinetrack", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def emulate(tmp: Path, *args: str) -> tuple[subprocess.Popen, Path]:
    link = tmp / "dev"
    p = kinetrack("emulate", "--link", str(link), "--truth", str(tmp / "truth"), "--wait-reader", *args)
    if not p.stdout.readline().strip():
        raise AssertionError(p.stderr.read())
    return p, link


def stop(p: subprocess.Popen, timeout: float = 30) -> tuple[int, str]:
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=timeout)
    return p.returncode, err


def wait_for_bytes(out: Path, timeout_s: float = 30.0) -> None:
    """Until the recorder has stored its first bytes (it has started and opened the port)."""
    deadline = time.monotonic() + timeout_s
    raw = out / "raw.bin"
    while not (raw.exists() and raw.stat().st_size > 0):
        if time.monotonic() > deadline:
            raise AssertionError("the recorder stored nothing")
        time.sleep(0.05)


def clean_frame_of(raw_offsets: np.ndarray, clean_len: int, events: list[dict]) -> np.ndarray:
    """Map byte offsets in raw.bin back to clean-stream offsets through the fault log."""
    keep = np.ones(clean_len, dtype=bool)
    for e in events:
        if "length" in e:
            keep[e["offset"] : e["offset"] + e["length"]] = False
    return np.flatnonzero(keep)[raw_offsets]


def damaged_frames(events: list[dict]) -> set[int]:
    out = set()
    for e in events:
        first = e["offset"] // FRAME_BYTES
        last = (e["offset"] + e.get("length", 1) - 1) // FRAME_BYTES
        out.update(range(first, last + 1))
    return out


def test_clean_stream_is_recorded_exactly(tmp_path):
    ticks, data, _ = sent_packets("walking", 2, 8.0)
    emu, link = emulate(tmp_path, "--scenario", "walking", "--seed", "2", "--duration", "8", "--speed", "8")
    out = tmp_path / "rec"
    rec = kinetrack("record", "--port", str(link), "-o", str(out), "--placement", "lower_back", "--subject", "P01")
    assert emu.wait(timeout=60) == 0
    rc, err = stop(rec)
    assert rc == 0, err
    assert "Traceback" not in err and f"wrote {out}" in err
    assert (out / "raw.bin").read_bytes() == oracle_encode(ticks, data)
    r = read_recording(out)
    assert r.finalised and not r.decoded_from_raw
    np.testing.assert_array_equal(r.column("tick"), ticks.astype(np.int64))
    np.testing.assert_array_equal(r.raw, data)
    np.testing.assert_array_equal(r.column("byte_offset"), FRAME_BYTES * np.arange(len(ticks)))
    qc = r.meta["qc"]
    assert qc["frames"] == len(ticks)
    for counter in ("framing_errors", "bytes_skipped", "gaps", "duplicate_ticks"):
        assert qc[counter] == 0, counter
    assert r.meta["placement"] == "lower_back" and r.meta["subject"] == "P01"
    from kinetrack.calibrate import load_profile

    np.testing.assert_allclose(r.vectors("acc", "m_s2"), np.asarray(load_profile(DEVICE).apply(data).acc_m_s2))


def test_faults_are_accounted_for(tmp_path):
    ticks, data, _ = sent_packets("walking", 0, 10.0)
    emu, link = emulate(
        tmp_path, "--scenario", "walking", "--duration", "10", "--speed", "10", "--faults", "drop=0.03,flip=0.03,seed=5"
    )
    out = tmp_path / "rec"
    rec = kinetrack("record", "--port", str(link), "-o", str(out))
    assert emu.wait(timeout=60) == 0
    rc, err = stop(rec)
    assert rc == 0, err
    log = json.loads((tmp_path / "truth" / "faults.json").read_text())
    events = log["events"]
    clean = oracle_encode(ticks, data)
    raw = (out / "raw.bin").read_bytes()
    assert raw == expected_received(clean, events)

    r = read_recording(out)
    qc = r.meta["qc"]
    assert qc["bytes_in"] == len(raw)
    drops = [e for e in events if e["kind"] == "drop"]
    assert drops and qc["framing_errors"] >= 1
    assert qc["framing_errors"] <= len(events)
    # every packet no fault touched is decoded exactly where it was sent
    clean_off = clean_frame_of(r.column("byte_offset"), len(clean), events)
    frame = clean_off // FRAME_BYTES
    aligned = clean_off % FRAME_BYTES == 0
    damaged = damaged_frames(events)
    intact = sorted(set(range(len(ticks))) - damaged)
    decoded_at = {int(k): i for i, k in enumerate(frame) if aligned[i]}
    assert all(k in decoded_at for k in intact)
    for k in intact:
        i = decoded_at[k]
        assert r.column("tick")[i] == ticks[k]
        np.testing.assert_array_equal(r.raw[i], data[k])
    # a damaged packet that still decoded differs from what was sent by the one flipped bit
    for k in damaged & set(decoded_at):
        i = decoded_at[k]
        sent = np.concatenate([[ticks[k]], data[k]]).astype(np.uint16)
        got = np.concatenate([[r.column("tick")[i]], r.raw[i]]).astype(np.uint16)
        assert sum(bin(int(x)).count("1") for x in (sent ^ got)) <= 1
    # nothing decoded out of thin air: at most one unaligned (false) packet per fault
    assert int((~aligned).sum()) <= len(events)
    assert qc["frames"] == r.samples.num_rows
    # every received byte is a decoded packet's or counted as skipped (the truncated tail too)
    assert 22 * qc["frames"] + qc["bytes_skipped"] == len(raw)


def test_overrun_of_a_stalled_recorder_is_accounted_for(tmp_path):
    ticks, data, _ = sent_packets("walking", 0, 12.0)
    emu, link = emulate(
        tmp_path, "--scenario", "walking", "--duration", "12", "--speed", "6", "--faults", "overrun=600"
    )
    out = tmp_path / "rec"
    rec = kinetrack("record", "--port", str(link), "-o", str(out))
    wait_for_bytes(out)
    rec.send_signal(signal.SIGSTOP)  # the host stops reading, as under load
    time.sleep(1.0)
    rec.send_signal(signal.SIGCONT)
    assert emu.wait(timeout=60) == 0
    rc, err = stop(rec)
    assert rc == 0, err
    log = json.loads((tmp_path / "truth" / "faults.json").read_text())
    assert log["counts"]["overrun_bytes"] > 0
    raw = (out / "raw.bin").read_bytes()
    assert raw == expected_received(oracle_encode(ticks, data), log["events"])
    r = read_recording(out)
    assert r.meta["qc"]["framing_errors"] >= 1
    assert r.meta["qc"]["gaps"] >= 1
    assert r.samples.num_rows < len(ticks)


def test_sigkill_loses_at_most_a_second(tmp_path):
    speed = 4.0
    ticks, data, t = sent_packets("walking", 1, 40.0)
    emu, link = emulate(tmp_path, "--scenario", "walking", "--seed", "1", "--duration", "40", "--speed", str(speed))
    out = tmp_path / "rec"
    rec = kinetrack("record", "--port", str(link), "-o", str(out))
    wait_for_bytes(out)
    time.sleep(2.0)
    rec.send_signal(signal.SIGKILL)
    rec.wait(timeout=10)
    # Take over the port at once: what the recorder never read is still in the pty.
    import select
    import termios
    import tty  # noqa: E401

    fd = os.open(str(link), os.O_RDONLY | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(fd, termios.TCSANOW)
    time.sleep(0.05)
    try:
        leftover = os.read(fd, 1 << 20)
    except BlockingIOError:
        leftover = b""
    rest = bytearray()
    while True:
        r, _, _ = select.select([fd], [], [], 0.5)
        if not r:
            if emu.poll() is not None:
                break
            continue
        try:
            chunk = os.read(fd, 1 << 16)
        except OSError:
            break
        if not chunk:
            break
        rest += chunk
    os.close(fd)
    emu.wait(timeout=60)
    raw = (out / "raw.bin").read_bytes()
    clean = oracle_encode(ticks, data)
    log = json.loads((tmp_path / "truth" / "faults.json").read_text())
    assert raw and raw == clean[: len(raw)]  # every byte received, in order
    assert raw + leftover + bytes(rest) == expected_received(clean, log["events"])
    # what the recorder had not taken when killed is less than 1 s of stream
    starts = schedule(t, speed)
    one_second = max(np.searchsorted(starts, s + 1.0) - i for i, s in enumerate(starts))
    assert len(leftover) <= one_second * FRAME_BYTES
    assert json.loads((out / "meta.json").read_text())["finalised"] is False
    # the crashed recording reads, and decode rebuilds a valid table from the raw bytes
    r = read_recording(out)
    assert r.decoded_from_raw
    dec = kinetrack("decode", str(out))
    _, err = dec.communicate(timeout=60)
    assert dec.returncode == 0, err
    r = read_recording(out)
    n = len(raw) // FRAME_BYTES
    assert not r.decoded_from_raw and r.samples.num_rows == n
    np.testing.assert_array_equal(r.column("tick"), ticks[:n].astype(np.int64))
    np.testing.assert_array_equal(r.raw, data[:n])


def test_unplug_and_replug(tmp_path):
    ticks, data, t = sent_packets("rest", 0, 12.0)
    emu, link = emulate(
        tmp_path, "--scenario", "rest", "--duration", "12", "--speed", "4", "--faults", "disconnect=4+3"
    )
    out = tmp_path / "rec"
    rec = kinetrack("record", "--port", str(link), "-o", str(out))
    assert emu.wait(timeout=60) == 0
    rc, err = stop(rec)
    assert rc == 0, err
    assert "frames/s" in err and "down [" in err  # the live status line
    log = json.loads((tmp_path / "truth" / "faults.json").read_text())
    cut = next(e for e in log["events"] if e["kind"] == "disconnect")
    raw = (out / "raw.bin").read_bytes()
    assert raw == expected_received(oracle_encode(ticks, data), log["events"])
    events = read_events(out)
    kinds = [e["event"] for e in events]
    i = kinds.index("disconnect")
    assert kinds[i + 1] == "reconnect"
    assert events[i + 1]["gap_s"] > 0
    assert events[i]["raw_offset"] == cut["offset"]  # the gap sits where bytes stopped
    r = read_recording(out)
    k0, k1 = cut["frames"]
    expected_ticks = np.concatenate([ticks[:k0], ticks[k1:]]).astype(np.int64)
    np.testing.assert_array_equal(r.column("tick"), expected_ticks)
    assert r.meta["qc"]["gaps"] >= 1
    assert r.meta["qc"]["disconnects"] >= 1
    # the decoder's estimate of packets lost in the gap matches what the emulator dropped
    assert r.meta["qc"]["missing_frames"] == pytest.approx(k1 - k0, rel=0.1)
    # the recording's time keeps the lost interval (3 s of device time) instead of closing it
    dt = np.diff(r.column("time_s"))
    assert dt.max() == pytest.approx(t[k1] - t[k0 - 1], abs=2 / 512)


def test_records_from_a_pyserial_url(tmp_path):
    """The recorder is stopped as soon as the device has sent everything and hung up, usually
    before it has read it all (it connects first, then sets up the recording): what the host
    had received by the stop is stored, and the hang-up is logged after the last byte."""
    ticks, data, _ = sent_packets("rest", 0, 3.0)
    clean = oracle_encode(ticks, data)
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]

    def serve():
        conn, _ = server.accept()
        with conn:
            for i in range(0, len(clean), 100):
                conn.sendall(clean[i : i + 100])
                time.sleep(0.005)

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    out = tmp_path / "rec"
    rec = kinetrack("record", "--port", f"socket://127.0.0.1:{port}", "-o", str(out))
    th.join(timeout=30)
    assert not th.is_alive(), "the recorder never connected"
    rc, err = stop(rec)
    server.close()
    assert rc == 0, err
    assert (out / "raw.bin").read_bytes() == clean
    np.testing.assert_array_equal(read_recording(out).column("tick"), ticks.astype(np.int64))
    hangups = [e for e in read_events(out) if e["event"] == "disconnect"]
    assert [e["raw_offset"] for e in hangups] == [len(clean)]


def test_duration_ends_an_empty_session_cleanly(tmp_path):
    out = tmp_path / "rec"
    rec = kinetrack("record", "--port", "loop://", "-o", str(out), "--duration", "0.5", "--subject", "S1")
    _, err = rec.communicate(timeout=60)
    assert rec.returncode == 0, err
    r = read_recording(out)
    assert r.finalised and r.samples.num_rows == 0 and r.meta["raw_bytes"] == 0
    assert [e["event"] for e in r.events][0] == "session_start"
    assert r.events[-1]["event"] == "session_stop"


def test_periodic_status_events_are_logged(tmp_path, monkeypatch):
    """Every STATUS_EVENT_S the recorder logs its counters; with the period at zero this runs on
    every loop, so a fault in that event (as once crashed every session past 10 s) shows here."""
    import io

    from kinetrack.calibrate import load_profile
    from kinetrack.source import recorder

    monkeypatch.setattr(recorder, "STATUS_EVENT_S", 0.0)
    out = tmp_path / "rec"
    recorder.record("loop://", out, load_profile("thesis-nelson2005"), duration_s=0.3, status_out=io.StringIO())
    status = [e for e in read_recording(out).events if e["event"] == "status"]
    assert status and status[-1]["frames"] == 0 and status[-1]["raw_bytes"] == 0
    assert "framing_errors" in status[-1]
