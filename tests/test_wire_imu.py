"""The framed IMU wire format through the binding: golden vectors (shared with the firmware's C
tests and the Rust tests), a pure-Python oracle of the layout, resynchronisation properties
(hypothesis), save/restore, and bad input."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from kinetrack import _core, wire_imu

VECTORS = Path(__file__).resolve().parent / "vectors" / "imu"


def read_hex(path: Path) -> bytes:
    return bytes.fromhex(" ".join(ln for ln in path.read_text().splitlines() if not ln.startswith("#")))


def crc16(data: bytes) -> int:  # oracle: CRC-16/CCITT-FALSE written out bit by bit
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def oracle_frame(seq: int, time_us: int, sensor_id: int, data: list[int]) -> bytes:
    body = struct.pack(">BBHIBB7h", 23, 1, seq, time_us, sensor_id, 1, *data)
    return b"\xa5\x5a" + body + struct.pack(">H", crc16(body))


NAMES = sorted(p.stem for p in VECTORS.glob("*.hex"))


def test_there_are_vectors() -> None:
    assert len(NAMES) >= 15


@pytest.mark.parametrize("name", NAMES)
def test_golden_vector(name: str) -> None:
    raw = read_hex(VECTORS / f"{name}.hex")
    doc = json.loads((VECTORS / f"{name}.expected.json").read_text())
    frames, stats = wire_imu.decode(raw)
    assert stats.as_dict() == doc["stats"]
    want = doc["frames"]
    assert len(frames) == len(want)
    for key in ("byte_offset", "seq", "time_us", "time_us_unwrapped", "sensor_id"):
        assert getattr(frames, key).tolist() == [f[key] for f in want], key
    assert frames.data.tolist() == [f["data"] for f in want]
    np.testing.assert_array_equal(frames.time_s, frames.time_us_unwrapped / 1e6)


@pytest.mark.parametrize("name", NAMES)
def test_golden_vector_streamed_in_odd_chunks_with_state_round_trip(name: str) -> None:
    raw = read_hex(VECTORS / f"{name}.hex")
    doc = json.loads((VECTORS / f"{name}.expected.json").read_text())
    dec = wire_imu.ImuDecoder()
    parts = []
    for i in range(0, len(raw), 5):
        parts.append(dec.feed(raw[i : i + 5]))
        state = json.loads(json.dumps(dec.get_state()))
        dec = wire_imu.ImuDecoder()
        dec.set_state(state)
    parts.append(dec.finish())
    frames = wire_imu.ImuFrames.concat(parts)
    assert dec.stats().as_dict() == doc["stats"]
    assert frames.byte_offset.tolist() == [f["byte_offset"] for f in doc["frames"]]


def test_encoder_matches_the_oracle_layout() -> None:
    rng = np.random.default_rng(1)
    data = rng.integers(-32768, 32768, size=(50, 7))
    t = rng.integers(0, 2**32, size=50)
    sid = rng.integers(0, 256, size=50)
    raw = wire_imu.encode(t, sid, data, first_seq=65530)
    want = b"".join(oracle_frame((65530 + i) % 65536, int(t[i]), int(sid[i]), data[i].tolist()) for i in range(50))
    assert raw == want
    assert crc16(b"123456789") == 0x29B1


def test_split_by_sensor_and_channels() -> None:
    data = np.arange(6 * 7).reshape(6, 7) - 20
    frames, _ = wire_imu.decode(wire_imu.encode(np.arange(6) * 1000, [0, 1, 2, 0, 1, 2], data))
    one = frames.sensor(1)
    assert one.seq.tolist() == [1, 4]
    np.testing.assert_array_equal(one.acc_counts, data[[1, 4], 0:3])
    np.testing.assert_array_equal(one.gyr_counts, data[[1, 4], 3:6])
    np.testing.assert_array_equal(one.temp_counts, data[[1, 4], 6])


def test_a_flipped_data_bit_is_caught_here_but_not_in_the_thesis_format() -> None:
    data = np.full((3, 7), 1000)
    raw = bytearray(wire_imu.encode([0, 1000, 2000], [0, 0, 0], data))
    raw[28 + 13] ^= 0x01  # frame 1, acc x low byte
    frames, stats = wire_imu.decode(bytes(raw))
    assert stats.crc_errors == 1 and stats.lost_frames == 1 and frames.seq.tolist() == [0, 2]
    thesis = bytearray(_core.encode_thesis([0, 1, 2], np.full((3, 9), 1000)))
    thesis[22 + 3] ^= 0x01
    tf, ts = _core.decode_thesis(bytes(thesis))
    assert ts["framing_errors"] == 0 and tf["data"][1, 0] == 1001  # accepted, wrong value


frame_st = st.tuples(
    st.integers(0, 2**32 - 1), st.integers(0, 255), st.lists(st.integers(-32768, 32767), min_size=7, max_size=7)
)


@settings(max_examples=150, deadline=None)
@given(
    samples=st.lists(frame_st, min_size=1, max_size=15),
    garbage=st.lists(st.binary(max_size=40), min_size=15, max_size=15),
    chunk=st.integers(1, 70),
)
def test_resync_after_arbitrary_garbage(samples, garbage, chunk) -> None:
    # A false candidate inside garbage passes the CRC with probability 2^-16; with <= 40 bytes
    # per gap the chance of a spurious failure is below 1e-6 per example.
    raw, want_offsets = b"", []
    for i, (t, sid, d) in enumerate(samples):
        raw += garbage[i]
        want_offsets.append(len(raw))
        raw += oracle_frame(i, t, sid, d)
    dec = wire_imu.ImuDecoder()
    parts = [dec.feed(raw[i : i + chunk]) for i in range(0, len(raw), chunk)] + [dec.finish()]
    frames = wire_imu.ImuFrames.concat(parts)
    assert frames.byte_offset.tolist() == want_offsets
    assert frames.data.tolist() == [d for _, _, d in samples]
    s = dec.stats()
    assert s.bytes_skipped == sum(len(g) for g in garbage[: len(samples)])
    assert s.lost_frames == 0 and s.frames == len(samples)


@settings(max_examples=150, deadline=None)
@given(
    samples=st.lists(frame_st, min_size=3, max_size=10),
    victim=st.integers(1, 8),
    cut=st.integers(1, 27),
    drop=st.integers(1, 10),
)
def test_dropped_bytes_lose_exactly_one_frame(samples, victim, cut, drop) -> None:
    victim = 1 + victim % (len(samples) - 2)
    frames_b = [oracle_frame(i, t, s, d) for i, (t, s, d) in enumerate(samples)]
    f = frames_b[victim]
    # Dropping [cut, cut+drop) leaves the same bytes as dropping the same count starting in the
    # next frame when the tail of this frame repeats `drop` bytes later (e.g. a CRC byte 0xA5
    # before the next sync): then losing the next frame is an equally true reading. Skip that.
    after = f + b"".join(frames_b[victim + 1 :])
    assume(after[cut : len(f)] != after[cut + drop : len(f) + drop])
    frames_b[victim] = f[:cut] + f[cut + drop :]
    frames, stats = wire_imu.decode(b"".join(frames_b))
    assert frames.seq.tolist() == [i for i in range(len(samples)) if i != victim]
    assert stats.lost_frames == 1


def test_bad_input_is_named() -> None:
    with pytest.raises(_core.CoreError, match="bytes, not str"):
        wire_imu.decode("A55A")  # type: ignore[arg-type]
    with pytest.raises(_core.CoreError, match=r"shape \(N, 7\)"):
        wire_imu.encode([0], [0], [[0] * 9])
    with pytest.raises(_core.CoreError, match="integers"):
        wire_imu.encode([0.5], [0], [[0] * 7])
    with pytest.raises(_core.CoreError, match=r"data\[0, 3\] \(gyr_x\) is 40000"):
        wire_imu.encode([0], [0], [[0, 0, 0, 40000, 0, 0, 0]])
    with pytest.raises(_core.CoreError, match="time_us"):
        wire_imu.encode([-1], [0], [[0] * 7])
    with pytest.raises(_core.CoreError, match="sensor_id"):
        wire_imu.encode([0], [256], [[0] * 7])
    with pytest.raises(_core.CoreError, match="sensor_id has 1 samples but data has 2"):
        wire_imu.encode([0, 1], [0], [[0] * 7, [0] * 7])
    dec = wire_imu.ImuDecoder()
    dec.feed(oracle_frame(0, 0, 0, [0] * 7)[:10])
    state = dec.get_state()
    state["stats"]["bytes_in"] += 3
    with pytest.raises(_core.CoreError, match="do not add up"):
        wire_imu.ImuDecoder().set_state(state)
    with pytest.raises(_core.CoreError, match="get_state"):
        wire_imu.ImuDecoder().set_state({"pending": "x"})
