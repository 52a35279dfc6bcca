"""Lab Streaming Layer: `kinetrack record --lsl NAME` from the emulator on a real pty; an inlet in
this process receives what the device sent — every raw word and calibrated value equal to the
recording's rows, the channel metadata (labels, units, types), the profile's nominal rate, and
timestamps that are the device clock plus the one offset logged in the recording's events.

Discovery is confined to this machine (lsl_api.cfg ResolveScope = machine, multicast on
127.0.0.1); liblsl itself binds its data port on every interface and has no setting to narrow it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from kinetrack.export.lsl import CALIBRATED
from kinetrack.io.recording import read_events, read_recording

pytestmark = pytest.mark.slow  # real emulator and recorder processes for a few seconds

LSL_CFG = """[ports]
IPv6 = disable
[multicast]
ResolveScope = machine
ListenAddress = 127.0.0.1
[lab]
KnownPeers = {127.0.0.1}
[log]
level = -2
"""


@pytest.fixture(scope="module")
def pylsl(tmp_path_factory):
    cfg = tmp_path_factory.mktemp("lsl") / "lsl_api.cfg"
    cfg.write_text(LSL_CFG)
    os.environ["LSLAPICFG"] = str(cfg)  # read by liblsl when it first starts, here and in children
    try:
        import pylsl
    except (ImportError, RuntimeError, OSError) as exc:
        pytest.skip(f"pylsl / liblsl unavailable: {exc}")
    return pylsl


def kinetrack(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "kinetrack", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def channels(info) -> list[tuple[str, str, str]]:
    out, ch = [], info.desc().child("channels").child("channel")
    while not ch.empty():
        out.append((ch.child_value("label"), ch.child_value("unit"), ch.child_value("type")))
        ch = ch.next_sibling()
    return out


def test_inlet_receives_what_the_device_sent(tmp_path, pylsl):
    link, out = tmp_path / "dev", tmp_path / "rec"
    emu = kinetrack(
        "emulate",
        "--scenario",
        "walking",
        "--seed",
        "3",
        "--duration",
        "6",
        "--speed",
        "2",
        "--link",
        str(link),
        "--wait-reader",
    )
    assert emu.stdout.readline().strip(), emu.stderr.read()
    rec = kinetrack(
        "record", "--port", str(link), "-o", str(out), "--subject", "P9", "--lsl", "kt-test", "--lsl-wait", "30"
    )
    try:
        found = {}
        for part in ("raw", "cal"):
            s = pylsl.resolve_byprop("source_id", f"kt-test-P9-{part}", timeout=30)
            assert s, f"no {part} outlet"
            found[part] = pylsl.StreamInlet(s[0], max_buflen=60)
            found[part].open_stream(timeout=10)
        got = {"raw": ([], []), "cal": ([], [])}
        deadline = time.monotonic() + 60
        while emu.poll() is None and time.monotonic() < deadline:
            for part, inlet in found.items():
                x, t = inlet.pull_chunk(timeout=0.1)
                got[part][0].extend(x)
                got[part][1].extend(t)
        assert emu.wait(timeout=60) == 0
        time.sleep(1.0)  # the recorder's last chunk
        rec.send_signal(signal.SIGTERM)
        _, err = rec.communicate(timeout=30)
        assert rec.returncode == 0, err
        for part, inlet in found.items():
            x, t = inlet.pull_chunk(timeout=1.0)
            got[part][0].extend(x)
            got[part][1].extend(t)
        info_raw, info_cal = found["raw"].info(timeout=5), found["cal"].info(timeout=5)
    finally:
        for p in (emu, rec):
            if p.poll() is None:
                p.kill()
                p.communicate()

    r = read_recording(out)
    n = r.samples.num_rows
    time_s = r.column("time_s")
    raw_rows = r.words.astype(np.int64)
    cal_rows = np.column_stack([r.column(c[0]) for c in CALIBRATED])
    offset = next(e for e in read_events(out) if e["event"] == "lsl_clock")["lsl_minus_device_s"]

    # Metadata: labels, units, types; the thesis profile's nominal 30 Hz.
    assert info_cal.nominal_srate() == 30.0 and info_raw.nominal_srate() == 30.0
    assert channels(info_cal) == [c[1:] for c in CALIBRATED]
    assert channels(info_raw) == [(f"raw_{i}", "counts", "Raw") for i in range(raw_rows.shape[1])]
    assert info_cal.type() == "IMU" and info_cal.channel_format() == pylsl.cf_double64

    # What arrived is every row of the recording, exactly (the recorder waited for the inlets).
    for part, rows in (("raw", raw_rows), ("cal", cal_rows)):
        x, t = np.asarray(got[part][0]), np.asarray(got[part][1])
        assert n > 100 and len(x) == n, f"{part}: received {len(x)} of {n} samples"
        np.testing.assert_array_equal(x, rows)
        # LSL time = device time + the one offset the recording logged.
        np.testing.assert_allclose(t - time_s, offset, atol=1e-6)
