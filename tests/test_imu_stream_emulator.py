"""The emulator sending imu28 frames: in process, on a real pty read here, against the independent
oracle encoder; pacing by the 28-byte frame and faults logged in 28-byte frames."""

from __future__ import annotations

import os
import termios
import threading
import tty

import numpy as np
import pytest

from kinetrack.errors import KinetrackError
from kinetrack.source.emulator import BYTES_PER_S, Emulator, schedule, simulate_emission
from kinetrack.source.faults import FaultSpec, expected_received
from pty_reader import drain_pty
from test_imu_stream_recording import oracle_encode


def run_and_read(emission, faults: FaultSpec, speed: float = 4.0) -> tuple[bytes, Emulator, list]:
    # In process the emulator cannot see us as a reader (it looks for *other* processes), so
    # the slave is opened in its open callback, before the first byte is sent.
    fds: list[int] = []
    ready = threading.Event()

    def on_open(path: str) -> None:
        fd = os.open(path, os.O_RDONLY | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(fd, termios.TCSANOW)
        fds.append(fd)
        ready.set()

    emu = Emulator(emission, speed=speed, faults=faults, seed=0, on_open=on_open)
    log: list = []
    th = threading.Thread(target=lambda: log.append(emu.run()), daemon=True)
    th.start()
    assert ready.wait(10)
    out = drain_pty(fds[0], 30.0, th.is_alive)
    th.join(10)
    return out, emu, log[0].events


@pytest.fixture(scope="module")
def emission():
    em, stream = simulate_emission("rest", "modern-imu", seed=1, duration_s=1.5)
    return em


def test_emission_is_the_simulators_frames(emission):
    assert emission.wire_format == "imu28" and emission.frame_bytes == 28
    assert len(emission.send_s) == pytest.approx(300, abs=1)  # 200 frames/s
    assert emission.encode() == oracle_encode(emission.ticks, emission.seq, 0, emission.words)


def test_pacing_uses_the_28_byte_frame():
    t = np.array([0.0, 0.0, 0.0, 1.0])
    line = 28 / BYTES_PER_S
    np.testing.assert_allclose(schedule(t, 1.0, 28), [0, line, 2 * line, 1.0])


def test_clean_frames_arrive_byte_exact(emission):
    got, emu, events = run_and_read(emission, FaultSpec())
    assert events == []
    assert got == oracle_encode(emission.ticks, emission.seq, 0, emission.words)
    assert emu.bytes_written == len(got)


def test_faults_are_logged_in_28_byte_frames(emission):
    got, emu, events = run_and_read(emission, FaultSpec(flip_p=0.1, drop_p=0.1, seed=4))
    clean = oracle_encode(emission.ticks, emission.seq, 0, emission.words)
    assert {e["kind"] for e in events} == {"flip", "drop"}
    assert got == expected_received(clean, events)
    for e in events:  # each event names its frame: its bytes lie inside that frame
        assert e["offset"] // 28 == e["frame"]
        assert (e["offset"] + e.get("length", 1) - 1) // 28 == e["frame"]


def test_a_device_of_unknown_scenario_is_refused():
    with pytest.raises(KinetrackError, match="unknown scenario"):
        simulate_emission("juggling", "modern-imu", seed=0, duration_s=1.0)
