"""The emulator: a real pseudo-terminal in a real subprocess, read here byte by byte and compared
with the simulator's packets encoded by hand (Table 5.1), with faults accounted exactly."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import termios
import time
import tty

import numpy as np
import pytest

from kinetrack.errors import KinetrackError
from kinetrack.source.emulator import BYTES_PER_S, FRAME_BYTES, schedule
from kinetrack.source.faults import expected_received, parse_faults
from pty_reader import drain_pty
from thesis_stream_oracle import oracle_encode, sent_packets


def start_emulator(*args: str) -> tuple[subprocess.Popen, str]:
    p = subprocess.Popen(
        [sys.executable, "-m", "kinetrack", "emulate", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    path = p.stdout.readline().strip()
    if not path:
        raise AssertionError(f"emulator printed no path: {p.stderr.read()}")
    return p, path


def read_pty(path: str, until_s: float = 30.0, pause_after_open_s: float = 0.0) -> bytes:
    """Read the slave until the emulator closes it (EIO), like a minimal serial reader."""
    fd = os.open(path, os.O_RDONLY | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(fd, termios.TCSANOW)  # TCSAFLUSH would discard what is buffered
    if pause_after_open_s:
        time.sleep(pause_after_open_s)  # a reader that does not keep up
    return drain_pty(fd, until_s)


def test_fault_spec_parses_and_names_bad_items():
    f = parse_faults("drop=0.01,flip=0.02,overrun=512,disconnect=3+1.5,disconnect=1+0.5,seed=9")
    assert (f.drop_p, f.flip_p, f.rx_buffer_bytes, f.seed) == (0.01, 0.02, 512, 9)
    assert [(d.at_s, d.for_s) for d in f.disconnects] == [(1.0, 0.5), (3.0, 1.5)]
    with pytest.raises(KinetrackError, match="drop=2"):
        parse_faults("drop=2")
    with pytest.raises(KinetrackError, match="unknown fault 'melt'"):
        parse_faults("melt=1")
    with pytest.raises(KinetrackError, match="AT\\+FOR"):
        parse_faults("disconnect=3")


def test_schedule_is_packet_timing_limited_by_the_line():
    # Packets produced together leave one line-time apart; spaced packets leave when produced.
    line = FRAME_BYTES / BYTES_PER_S
    t = np.array([0.0, 0.0, 0.0, 1.0, 1.0005, 2.0])
    np.testing.assert_allclose(schedule(t, 1.0), [0, line, 2 * line, 1.0, 1.0 + line, 2.0])
    np.testing.assert_allclose(schedule(t, 4.0), schedule(t, 1.0) / 4.0)
    assert BYTES_PER_S == 11520  # 115200 baud, 8N1


def test_streams_the_simulators_packets_byte_for_byte(tmp_path):
    ticks, data, _ = sent_packets("walking", 3, 4.0)
    p, path = start_emulator(
        "--scenario", "walking", "--seed", "3", "--duration", "4", "--speed", "8", "--truth", str(tmp_path)
    )
    got = read_pty(path)
    assert p.wait(timeout=30) == 0
    assert got == oracle_encode(ticks, data)
    info = json.loads((tmp_path / "emulator.json").read_text())
    assert info["frames"] == len(ticks) and info["bytes_written"] == len(got)
    faults = json.loads((tmp_path / "faults.json").read_text())
    assert faults["events"] == []
    assert (tmp_path / "truth.npz").exists()


def test_drops_and_flips_are_logged_where_they_happened(tmp_path):
    ticks, data, _ = sent_packets("walking", 0, 6.0)
    p, path = start_emulator(
        "--scenario",
        "walking",
        "--duration",
        "6",
        "--speed",
        "10",
        "--faults",
        "drop=0.05,flip=0.05,seed=4",
        "--truth",
        str(tmp_path),
    )
    got = read_pty(path)
    assert p.wait(timeout=30) == 0
    log = json.loads((tmp_path / "faults.json").read_text())
    clean = oracle_encode(ticks, data)
    assert log["counts"]["drop_events"] > 0 and log["counts"]["flips"] > 0
    assert got == expected_received(clean, log["events"])
    assert len(got) == len(clean) - log["counts"]["dropped_bytes"]
    # each flip changed exactly one bit of the byte it names
    for e in log["events"]:
        if e["kind"] == "flip":
            assert bin(clean[e["offset"]] ^ expected_received(clean, [e])[e["offset"]]).count("1") == 1


def test_faults_are_reproducible_from_their_seed(tmp_path):
    logs = []
    for run in ("a", "b"):
        d = tmp_path / run
        p, path = start_emulator(
            "--scenario",
            "rest",
            "--duration",
            "3",
            "--speed",
            "20",
            "--faults",
            "drop=0.1,flip=0.1,seed=11",
            "--truth",
            str(d),
        )
        read_pty(path)
        assert p.wait(timeout=30) == 0
        logs.append(json.loads((d / "faults.json").read_text())["events"])
    assert logs[0] == logs[1] and logs[0]


@pytest.mark.slow  # seconds of real pacing
def test_a_slow_reader_loses_bytes_as_overrun(tmp_path):
    # Host buffer of 300 bytes; the reader sleeps 1.5 s after opening: a UART would drop bytes.
    ticks, data, _ = sent_packets("walking", 0, 8.0)
    p, path = start_emulator(
        "--scenario", "walking", "--duration", "8", "--speed", "4", "--faults", "overrun=300", "--truth", str(tmp_path)
    )
    got = read_pty(path, pause_after_open_s=1.5)
    assert p.wait(timeout=30) == 0
    log = json.loads((tmp_path / "faults.json").read_text())
    lost = log["counts"]["overrun_bytes"]
    assert lost > 0
    assert got == expected_received(oracle_encode(ticks, data), log["events"])
    assert len(got) + lost == len(ticks) * FRAME_BYTES


@pytest.mark.slow  # seconds of real pacing
def test_link_follows_the_pty_across_a_disconnect(tmp_path):
    link = tmp_path / "dev"
    ticks, data, t = sent_packets("rest", 0, 6.0)
    p, path = start_emulator(
        "--scenario",
        "rest",
        "--duration",
        "6",
        "--speed",
        "4",
        "--faults",
        "disconnect=2+1.5",
        "--link",
        str(link),
        "--truth",
        str(tmp_path),
    )
    assert os.readlink(link) == path
    first = read_pty(str(link))  # ends when the emulator unplugs
    second_path = p.stdout.readline().strip()  # printed again on replug
    assert second_path and os.readlink(link) == second_path
    second = read_pty(str(link))
    assert p.wait(timeout=30) == 0
    log = json.loads((tmp_path / "faults.json").read_text())
    cut = [e for e in log["events"] if e["kind"] == "disconnect"][0]
    k0, k1 = cut["frames"]
    rel = t - t[0]
    assert rel[k0] >= 2.0 and rel[k0 - 1] < 2.0 and rel[k1] >= 3.5 and rel[k1 - 1] < 3.5
    clean = oracle_encode(ticks, data)
    assert first + second == expected_received(clean, log["events"])
    assert first == clean[: k0 * FRAME_BYTES]
    assert not link.exists()  # gone with the emulator


def test_serial_sources_open_urls_and_name_missing_ports(tmp_path):
    from kinetrack.errors import DeviceError
    from kinetrack.source.serial_port import ReconnectingPort, open_port

    events = []
    port = ReconnectingPort("loop://", on_event=lambda kind, **f: events.append(kind))
    port.open()
    port._port.write(b"\x00\x01\xff\xff")
    got = b""
    for _ in range(20):
        got += port.read()
        if len(got) >= 4:
            break
    port.close()
    assert got == b"\x00\x01\xff\xff" and events == ["open", "close"]
    with pytest.raises(DeviceError, match="/dev/ttyNOPE0 does not exist"):
        open_port("/dev/ttyNOPE0")
    with pytest.raises(DeviceError, match="cannot open port nosuch://x"):
        open_port("nosuch://x")


def test_reconnecting_port_waits_for_a_vanished_pty(tmp_path):
    from kinetrack.source.pty_port import PtyPort
    from kinetrack.source.serial_port import ReconnectingPort

    link = tmp_path / "dev"
    dev = PtyPort(link)
    events = []
    port = ReconnectingPort(str(link), on_event=lambda kind, **f: events.append((kind, f)))
    port.open()
    dev.write(b"abc")
    got = b""
    while len(got) < 3:
        got += port.read()
    dev.close()  # unplug: the link disappears with the pty
    for _ in range(10):
        assert port.read() == b""
    assert not port.connected and events[-1][0] == "disconnect"
    dev = PtyPort(link)  # replug
    dev.write(b"def")
    got = b""
    for _ in range(100):
        got += port.read()
        if len(got) >= 3:
            break
    port.close()
    dev.close()
    assert got == b"def"
    kinds = [k for k, _ in events]
    assert kinds == ["open", "disconnect", "reconnect", "close"]
    assert events[2][1]["gap_s"] > 0
