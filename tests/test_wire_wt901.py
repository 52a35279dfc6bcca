"""The WitMotion WT901 serial protocol: the golden vectors shared with the Rust tests (through
the binding, whole and in odd chunks with a state round trip), the device-side encoder against
the datasheet's byte layout written out here, and a simulated WT901 recorded through the live
writer whose table holds exactly the words sent and SI values matching the motion truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.calibrate import load_profile
from kinetrack.formats import wire_format
from kinetrack.formats import wt901 as fmt
from kinetrack.io.recording import read_recording
from kinetrack.io.recording_writer import RecordingWriter
from kinetrack.sim import simulate

VECTORS = Path(__file__).parent / "vectors" / "wt901"
NAMES = sorted(p.stem for p in VECTORS.glob("*.hex"))
DEVICE = "witmotion-wt901"


def load(name: str) -> tuple[bytes, dict]:
    text = (VECTORS / f"{name}.hex").read_text()
    data = bytes.fromhex(" ".join(line for line in text.splitlines() if not line.startswith("#")))
    return data, json.loads((VECTORS / f"{name}.expected.json").read_text())


def check(samples: dict, stats: dict, doc: dict) -> None:
    exp = doc["samples"]
    np.testing.assert_array_equal(samples["tick"], [s["index"] for s in exp])
    np.testing.assert_array_equal(samples["data"].reshape(-1, 7), np.array([s["data"] for s in exp]).reshape(-1, 7))
    angle = np.column_stack([samples[k] for k in ("angle_roll", "angle_pitch", "angle_yaw")])
    np.testing.assert_array_equal(angle, np.array([s["angle"] for s in exp]).reshape(-1, 3))
    np.testing.assert_array_equal(samples["byte_offset"], [s["byte_offset"] for s in exp])
    np.testing.assert_allclose(samples["time_s"], np.array([s["index"] for s in exp]) / doc["rate_hz"])
    assert dict(stats) == doc["stats"]


def test_there_are_vectors() -> None:
    assert len(NAMES) >= 9


def test_device_encoder_gives_the_clean_vector() -> None:
    """The vectors are packed independently (tests/vectors/wt901/make_vectors.py); the device-side
    encoder must give the same bytes for the same samples."""
    data, doc = load("clean")
    words = np.array([s["data"] for s in doc["samples"]])
    angle = np.array([s["angle"] for s in doc["samples"]])
    assert fmt.encode_samples(words, angle) == data


@pytest.mark.parametrize("name", NAMES)
def test_golden_vector(name: str) -> None:
    data, doc = load(name)
    check(*_core.decode_wt901(data, rate_hz=doc["rate_hz"]), doc)


@pytest.mark.parametrize("name", NAMES)
def test_golden_vector_in_odd_chunks_with_state_round_trip(name: str) -> None:
    data, doc = load(name)
    dec = _core.Wt901Decoder(rate_hz=doc["rate_hz"])
    parts = []
    for i in range(0, len(data), 7):
        parts.append(dec.feed(data[i : i + 7]))
        state = json.loads(json.dumps(dec.get_state()))
        dec = _core.Wt901Decoder(rate_hz=doc["rate_hz"])
        dec.set_state(state)
    parts.append(dec.finish())
    joined = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    check(joined, dec.stats(), doc)


def test_encoder_is_the_datasheet_layout() -> None:
    """0x55, type, four int16 words low byte first, then the low byte of the sum of the ten."""
    words = np.array([[1000, -2, 32767, -32768, 5, 300, 2512]])
    b = fmt.encode_samples(words, np.array([[16384, -16384, 100]]))
    assert len(b) == 33
    acc, gyr, ang = b[:11], b[11:22], b[22:]
    assert acc[:2] == b"\x55\x51" and gyr[:2] == b"\x55\x52" and ang[:2] == b"\x55\x53"
    assert acc[2:4] == bytes([1000 & 0xFF, 1000 >> 8]) and acc[4:6] == b"\xfe\xff"
    assert acc[8:10] == bytes([2512 & 0xFF, 2512 >> 8]) == gyr[8:10]  # temperature in both
    assert gyr[2:4] == b"\x00\x80" and ang[2:4] == b"\x00\x40"
    for p in (acc, gyr, ang):
        assert p[10] == sum(p[:10]) % 256


def test_bad_rate_and_state_are_refused() -> None:
    with pytest.raises(_core.CoreError, match="rate_hz"):
        _core.Wt901Decoder(rate_hz=0.0)
    dec = _core.Wt901Decoder(rate_hz=50.0)
    st = dec.get_state()
    st["stats"]["frames"] = 5
    with pytest.raises(_core.CoreError, match="packet counts"):
        dec.set_state(st)


def test_simulated_wt901_records_exactly_and_calibrates_to_the_truth(tmp_path) -> None:
    s = simulate("walking", DEVICE, seed=3, ideal=True, noise=False, scenario_options=dict(walk_s=4.0))
    wf = wire_format("wt901")
    em_bytes = fmt.encode_samples(s.words, s.angle)
    assert len(em_bytes) == wf.frame_bytes * len(s)
    w = RecordingWriter(tmp_path / "rec", load_profile(DEVICE), port="test://wt901")
    for i in range(0, len(em_bytes), 101):  # odd chunks: packets cut anywhere
        w.write(em_bytes[i : i + 101])
    w.finalise()
    r = read_recording(tmp_path / "rec")
    assert r.finalised and r.meta["wire_format"] == "wt901"
    np.testing.assert_array_equal(r.words, s.words)
    np.testing.assert_array_equal(r.column("tick"), np.arange(len(s)))
    np.testing.assert_allclose(r.column("time_s"), np.arange(len(s)) / 100.0)
    np.testing.assert_array_equal(r.column("angle_yaw"), s.angle[:, 2])
    qc = r.meta["qc"]
    assert qc["frames"] == len(s) and qc["checksum_errors"] == 0 and qc["incomplete_samples"] == 0
    # the protocol's scales: 16 g and 2000 °/s full scale, so an ideal device reads the truth
    # to within a quantisation step
    acc, gyr = r.vectors("acc", "m_s2"), r.vectors("gyr", "rad_s")
    np.testing.assert_allclose(acc, s.truth["acc_m_s2"], atol=16 * 9.80665 / 32768 * 1.01 + 0.02)
    np.testing.assert_allclose(gyr, s.truth["gyr_rad_s"], atol=np.deg2rad(2000 / 32768) * 1.01 + 0.005)
    temp = r.column("temp_x_c")
    np.testing.assert_allclose(temp, s.truth["temp_c"][:, 0], atol=0.011)
