"""The reference firmware as a Cortex-M3 image under QEMU (mps2-an385), end to end.

The image replays a simulator scenario through its synthetic ADC (a table generated at build
time, firmware/tools/make_sensor_table.py) and sends thesis packets out of its UART. Two runs:

- on a host pseudo-terminal recorded by `kinetrack record` (the emulated MCU -> pty -> recorder
  path a device builder uses), checked against the table: frame count, framing errors, samples;
- deterministically under `-icount` with the UART to a file, for the exact bytes and the
  per-packet cycle counts the firmware reports through semihosting.

Skipped with a message when the cross toolchain or QEMU is missing
(`scripts/install-firmware-toolchain.sh` installs them).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
import tty
from pathlib import Path

import numpy as np
import pytest

from kinetrack import _core

ROOT = Path(__file__).resolve().parents[1]
FIRMWARE = ROOT / "firmware"
BUILD = FIRMWARE / "build" / "mps2-an385"
ELF = BUILD / "kinetrack-fw.elf"
QEMU = "qemu-system-arm"
QEMU_ARGS = [
    "-M",
    "mps2-an385",
    "-display",
    "none",
    "-kernel",
    str(ELF),
    "-semihosting-config",
    "enable=on,target=native",
]
# one emulated instruction = 2^6 ns under -icount shift=6; SysTick counts 25 MHz = 40 ns
ICOUNT_SHIFT = 6

missing = [t for t in ("arm-none-eabi-gcc", "arm-none-eabi-size", QEMU) if shutil.which(t) is None]
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        bool(missing),
        reason=f"firmware QEMU test skipped: {', '.join(missing)} not found; "
        "run scripts/install-firmware-toolchain.sh (apt-get: gcc-arm-none-eabi "
        "libnewlib-arm-none-eabi qemu-system-arm)",
    ),
]


@pytest.fixture(scope="module")
def table() -> dict:
    r = subprocess.run(
        ["make", "-C", str(FIRMWARE), "image", f"PYTHON={sys.executable}"], capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, f"image build failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    t = json.loads((BUILD / "sensor_table.json").read_text())
    t["ticks_unwrapped"] = np.array(t["ticks_unwrapped"], dtype=np.int64)
    t["data"] = np.array(t["data"], dtype=np.int64)
    return t


def test_table_is_the_scenario(table: dict) -> None:
    # The table the MCU replays is the simulator's output for the scenario it names.
    from kinetrack.sim import simulate

    s = simulate(
        table["scenario"], device=table["device"], seed=table["seed"], scenario_options=table["options"] or None
    )
    np.testing.assert_array_equal(table["data"], np.asarray(s.data, dtype=np.int64))
    np.testing.assert_array_equal(table["ticks_unwrapped"] % 65536, np.asarray(s.ticks, dtype=np.int64))


def test_image_size(table: dict) -> None:
    r = subprocess.run(["arm-none-eabi-size", str(ELF)], capture_output=True, text=True, check=True)
    print(r.stdout)
    text, data, bss = (int(v) for v in r.stdout.splitlines()[1].split()[:3])
    n = len(table["ticks_unwrapped"])
    table_bytes = n * (4 + 9 * 2)
    assert text > table_bytes  # the table is in flash, with the code
    assert bss >= 4096  # the 4 KiB stack and the sampler state are in RAM


def test_icount_run_sends_the_table_exactly(table: dict, tmp_path: Path) -> None:
    out = tmp_path / "serial.bin"
    r = subprocess.run(
        [QEMU, *QEMU_ARGS, "-icount", f"shift={ICOUNT_SHIFT},sleep=on", "-serial", f"file:{out}", "-monitor", "none"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, f"QEMU: {r.stdout}\n{r.stderr}"
    m = dict(re.findall(r"(\w+)=(\d+)", r.stdout + r.stderr))
    n = len(table["ticks_unwrapped"])
    assert int(m["packets"]) == n and int(m["conversions"]) == 4 * n
    raw = out.read_bytes()
    frames, stats = _core.decode_thesis(raw)
    assert stats["frames"] == n and stats["framing_errors"] == 0 and stats["bytes_skipped"] == 0
    np.testing.assert_array_equal(frames["data"], table["data"])
    # under -icount the schedule is deterministic: each packet leaves at its table tick
    np.testing.assert_array_equal(frames["tick_unwrapped"], table["ticks_unwrapped"])
    assert raw == _core.encode_thesis(table["ticks_unwrapped"] % 65536, table["data"])
    ns_per_count = 1e9 / int(m["cpu_hz"])
    worst_instr = int(m["worst_packet_cycles"]) * ns_per_count / 2**ICOUNT_SHIFT
    mean_instr = int(m["mean_packet_cycles"]) * ns_per_count / 2**ICOUNT_SHIFT
    print(
        f"\nper packet: worst {worst_instr:.0f} instructions, mean {mean_instr:.0f} "
        f"(SysTick counts {m['worst_packet_cycles']} / {m['mean_packet_cycles']} at -icount shift={ICOUNT_SHIFT})"
    )


def _wait_for_open(pid: int, path: str, timeout_s: float) -> bool:
    real = os.path.realpath(path)
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            for fd in os.listdir(f"/proc/{pid}/fd"):
                try:
                    if os.readlink(f"/proc/{pid}/fd/{fd}") == real:
                        return True
                except OSError:
                    pass
        except FileNotFoundError:
            return False
        time.sleep(0.1)
    return False


def _start_paused_on_pty() -> tuple[subprocess.Popen, str]:
    """QEMU with the CPU stopped (-S) and UART0 on a new pty; `cont` on its monitor starts it."""
    qemu = subprocess.Popen(
        [QEMU, *QEMU_ARGS, "-chardev", "pty,id=ser0", "-serial", "chardev:ser0", "-monitor", "stdio", "-S"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    line = qemu.stdout.readline()
    m = re.search(r"redirected to (/dev/pts/\d+)", line)
    if not m:
        qemu.kill()
        pytest.fail(f"QEMU did not report its pty: {line!r}")
    return qemu, m.group(1)


def _cont(qemu: subprocess.Popen) -> None:
    qemu.stdin.write("cont\n")
    qemu.stdin.flush()


def test_emulated_mcu_to_pty_to_thesis_decoder(table: dict) -> None:
    """The pty path without the recorder: the host reads the pty and decodes as it arrives."""
    import select

    n = len(table["ticks_unwrapped"])
    run_s = table["ticks_unwrapped"][-1] / 512.0
    qemu, pty = _start_paused_on_pty()
    fd = os.open(pty, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    dec = _core.ThesisDecoder()
    parts = []
    try:
        tty.setraw(fd)
        time.sleep(1.5)  # QEMU notices an opened pty within about a second
        _cont(qemu)
        end = time.monotonic() + run_s + 60
        while time.monotonic() < end:
            ready, _, _ = select.select([fd], [], [], 0.2)
            if ready:
                try:
                    chunk = os.read(fd, 4096)
                except OSError:  # EIO: QEMU closed the pty (the firmware exited)
                    break
                if not chunk:
                    break
                parts.append(dec.feed(chunk))
            elif qemu.poll() is not None:
                break
        qemu.wait(timeout=30)
    finally:
        os.close(fd)
        if qemu.poll() is None:
            qemu.kill()
            qemu.wait()
    assert qemu.returncode == 0, "the firmware did not send every table packet"
    parts.append(dec.finish())
    stats = dec.stats()
    data = np.concatenate([p["data"] for p in parts])
    ticks = np.concatenate([p["tick_unwrapped"] for p in parts])
    print(f"\npty -> ThesisDecoder: {stats['frames']} frames, {stats['framing_errors']} framing errors")
    assert stats["frames"] == n and stats["framing_errors"] == 0 and stats["bytes_skipped"] == 0
    np.testing.assert_array_equal(data, table["data"])
    err = ticks - table["ticks_unwrapped"]
    assert np.all(err >= 0) and np.all(err <= 1)


def test_emulated_mcu_to_pty_to_kinetrack_record(table: dict, tmp_path: Path) -> None:
    from kinetrack.io.recording import read_recording

    n = len(table["ticks_unwrapped"])
    run_s = table["ticks_unwrapped"][-1] / 512.0
    qemu, pty = _start_paused_on_pty()
    rec = None
    hold = None
    try:
        # Hold the slave open in raw mode so QEMU sees the pty connected (it polls about once a
        # second and drops output while nobody has it open); this fd never reads.
        hold = os.open(pty, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(hold)
        out = tmp_path / "rec"
        rec = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "kinetrack",
                "record",
                "--port",
                pty,
                "-o",
                str(out),
                "--duration",
                f"{run_s + 12.0:.1f}",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert _wait_for_open(rec.pid, pty, 60.0), "kinetrack record never opened the pty"
        time.sleep(1.5)
        _cont(qemu)
        qemu.wait(timeout=run_s + 60)
        assert qemu.returncode == 0, "the firmware did not send every table packet"
        rec_out, rec_err = rec.communicate(timeout=60)
        assert rec.returncode == 0, f"kinetrack record failed: {rec_out}\n{rec_err}"
    finally:
        if hold is not None:
            os.close(hold)
        for p in (qemu, rec):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    r = read_recording(out)
    raw = (out / "raw.bin").read_bytes()
    frames, stats = _core.decode_thesis(raw)
    print(
        f"\nrecorded {len(raw)} bytes: {stats['frames']} frames, {stats['framing_errors']} framing "
        f"errors, {stats['bytes_skipped']} bytes skipped"
    )
    assert stats["frames"] == n
    assert stats["framing_errors"] == 0 and stats["bytes_skipped"] == 0
    np.testing.assert_array_equal(r.raw, table["data"])
    np.testing.assert_array_equal(frames["data"], table["data"])
    err = frames["tick_unwrapped"] - table["ticks_unwrapped"]
    print(
        f"sample error: 0 counts in all {n} x 9 fields; tick error vs table: "
        f"{np.count_nonzero(err == 0)} exact, max {int(np.abs(err).max())} ticks"
    )
    # A packet leaves at its table tick unless the host stalled QEMU across a tick interrupt
    # between the conversion and the send; more than a tick would be a schedule fault.
    assert np.all(err >= 0) and np.all(err <= 1)


IMU_ELF = BUILD / "kinetrack-fw-imu.elf"


@pytest.fixture(scope="module")
def imu_table() -> dict:
    r = subprocess.run(
        ["make", "-C", str(FIRMWARE), "image-imu", f"PYTHON={sys.executable}"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, f"IMU image build failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    t = json.loads((BUILD / "imu_table.json").read_text())
    return {k: (np.array(v, dtype=np.int64) if isinstance(v, list) else v) for k, v in t.items()}


def test_imu_image_driver_and_framed_format_under_icount(imu_table: dict, tmp_path: Path) -> None:
    """ICM-42688-P driver on the emulated chip -> framed IMU format -> UART -> Rust decoder."""
    out = tmp_path / "serial.bin"
    r = subprocess.run(
        [
            QEMU,
            "-M",
            "mps2-an385",
            "-display",
            "none",
            "-kernel",
            str(IMU_ELF),
            "-semihosting-config",
            "enable=on,target=native",
            "-icount",
            f"shift={ICOUNT_SHIFT},sleep=on",
            "-serial",
            f"file:{out}",
            "-monitor",
            "none",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    report = dict(re.findall(r"(\w+)=(\d+)", r.stdout + r.stderr))
    assert r.returncode == 0, f"QEMU: {r.stdout}\n{r.stderr}"
    n = len(imu_table["time_us"])
    assert int(report["init"]) == 0 and int(report["skipped"]) == 0 and int(report["fifo_errors"]) == 0
    frames, stats = _core.decode_imu(out.read_bytes())
    assert stats["frames"] == n and stats["crc_errors"] == 0 and stats["lost_frames"] == 0
    assert stats["bytes_skipped"] == 0
    np.testing.assert_array_equal(frames["seq"], np.arange(n) % 65536)
    np.testing.assert_array_equal(frames["data"][:, 0:3], imu_table["acc"])
    np.testing.assert_array_equal(frames["data"][:, 3:6], imu_table["gyr"])
    np.testing.assert_array_equal(frames["data"][:, 6], imu_table["temp8"] * 64)
    # the driver's clock starts at the first FIFO sample and follows the chip's timestamps
    np.testing.assert_array_equal(frames["time_us"], imu_table["time_us"] - imu_table["time_us"][0])
    worst_instr = int(report["worst_read_send_cycles"]) * (1e9 / int(report["cpu_hz"])) / 2**ICOUNT_SHIFT
    print(f"\nIMU image: {n} frames, worst FIFO read + send per tick {worst_instr:.0f} instructions")
