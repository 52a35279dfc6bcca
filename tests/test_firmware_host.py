"""The reference firmware's portable core, built with the system C compiler: its own host
tests (golden vectors, mocked ADC/UART/IMU bus) and its output decoded by the Rust decoders.

The C tests read tests/vectors/{thesis,imu} themselves; here we also feed the firmware
simulator output and check that the Rust decoders give back exactly what went in.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from kinetrack import _core

ROOT = Path(__file__).resolve().parents[1]
FIRMWARE = ROOT / "firmware"
STREAM = FIRMWARE / "build" / "host" / "stream"

pytestmark = [
    pytest.mark.slow,  # compiling the C suites with sanitizers takes about 5 s from clean
    pytest.mark.skipif(
        shutil.which("make") is None or (shutil.which("cc") is None and shutil.which("gcc") is None),
        reason="no C compiler or make on this machine: firmware host tests need the system gcc",
    ),
]


@pytest.fixture(scope="module")
def host_test_output() -> str:
    r = subprocess.run(["make", "-C", str(FIRMWARE), "host-test"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, f"firmware host tests failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r.stdout


@pytest.mark.parametrize("suite", ["thesis", "imu_frame", "icm42688"])
def test_c_suite_passes(host_test_output: str, suite: str) -> None:
    line = next(ln for ln in host_test_output.splitlines() if ln.startswith(f"{suite}: "))
    assert line.endswith(", 0 failed checks"), line
    assert int(line.split(" checks")[0].split(", ")[-1]) > 10, line


def test_c_checks_every_golden_vector(host_test_output: str) -> None:
    for fmt in ("thesis", "imu"):
        n = len(list((ROOT / "tests" / "vectors" / fmt).glob("*.hex")))
        assert f"{fmt} golden vectors: {n} checked" in host_test_output


def run_stream(mode: str, lines: list[str]) -> bytes:
    r = subprocess.run([str(STREAM), mode], input="\n".join(lines).encode(), capture_output=True, timeout=60)
    assert r.returncode == 0, r.stderr.decode()
    return r.stdout


def test_thesis_firmware_output_decodes_to_the_simulated_samples(host_test_output: str) -> None:
    from kinetrack.sim import simulate

    s = simulate("walking", seed=3, scenario_options=dict(rest_s=2.0, walk_s=6.0, stand_s=1.0, n_turns=0))
    lines = [" ".join(str(int(v)) for v in [t, *row]) for t, row in zip(s.ticks, s.data)]
    raw = run_stream("thesis", lines)
    assert len(raw) == 22 * len(s.ticks)
    frames, stats = _core.decode_thesis(raw)
    assert stats["frames"] == len(s.ticks)
    assert stats["framing_errors"] == 0 and stats["bytes_skipped"] == 0
    np.testing.assert_array_equal(frames["data"], s.data.astype(np.int64))
    np.testing.assert_array_equal(frames["tick"], s.ticks.astype(np.int64))
    # a peer: the Rust encoder lays out the same bytes
    assert raw == _core.encode_thesis(s.ticks, s.data)


def test_thesis_firmware_masks_and_orders_like_c1(host_test_output: str) -> None:
    # levels above 13 bits lose their high bits in the ADC read, as in C.1's `& 0x1FFF`
    raw = run_stream("thesis", ["7 " + " ".join(str(0xE000 | (100 * k)) for k in range(9))])
    frames, stats = _core.decode_thesis(raw)
    assert stats["frames"] == 1
    assert frames["data"][0].tolist() == [100 * k for k in range(9)]
    assert frames["tick"].tolist() == [7]


def test_imu_firmware_output_decodes_with_the_rust_decoder(host_test_output: str) -> None:
    rng = np.random.default_rng(5)
    n = 500
    time_us = (np.uint64(2**32 - 200_000) + 1000 * np.arange(n, dtype=np.uint64)) % np.uint64(2**32)
    sensor = np.arange(n) % 2
    data = rng.integers(-32768, 32768, size=(n, 7))
    lines = [" ".join(str(int(v)) for v in [t, sid, *row]) for t, sid, row in zip(time_us, sensor, data)]
    raw = run_stream("imu", lines)
    assert len(raw) == 28 * n
    frames, stats = _core.decode_imu(raw)
    assert stats["frames"] == n and stats["crc_errors"] == 0 and stats["lost_frames"] == 0
    assert stats["time_wraps"] == 1
    np.testing.assert_array_equal(frames["data"], data)
    np.testing.assert_array_equal(frames["seq"], np.arange(n))
    np.testing.assert_array_equal(frames["sensor_id"], sensor)
    np.testing.assert_array_equal(frames["time_us"], time_us.astype(np.int64))
    np.testing.assert_allclose(np.diff(frames["time_s"]), 1e-3, rtol=0, atol=1e-12)
    assert raw == _core.encode_imu(time_us, sensor, data)
