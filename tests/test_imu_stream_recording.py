"""Recording the framed imu28 format: bytes built by an independent encoder (struct-free numpy +
a bitwise CRC written here) go through the live writer, `read_recording`, `kinetrack decode` and
chunked iteration; the table must hold exactly the words sent, the µs clock unwrapped, and SI
values that match the motion truth. Bit flips are counted by the CRC and the sequence counter,
where the thesis format decodes the same damage as plausible wrong values."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest

from kinetrack.calibrate import load_profile
from kinetrack.estimate.recording_arrays import arrays_from_table
from kinetrack.io.recording import decode_recording, read_recording
from kinetrack.io.recording_chunks import iter_samples
from kinetrack.io.recording_writer import RecordingWriter
from kinetrack.sim import sample, simulate
from kinetrack.source.faults import FaultLog, FaultSpec, corrupt_frame

G = 9.80665
DEVICE = "modern-imu"


def crc16_ccitt_false(data: bytes) -> int:
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def oracle_encode(time_us, seq, sensor_id, words) -> bytes:
    """docs/wire-imu.md, version 1 kind 1, written out field by field."""
    out = bytearray()
    for t, s, w in zip(time_us, seq, words):
        body = bytes([23, 1]) + int(s).to_bytes(2, "big") + int(t).to_bytes(4, "big")
        body += bytes([sensor_id, 1]) + b"".join(int(x).to_bytes(2, "big", signed=True) for x in w)
        out += b"\xa5\x5a" + body + crc16_ccitt_false(body).to_bytes(2, "big")
    return bytes(out)


def oracle_counts(words) -> np.ndarray:
    """Offset binary: int16 word + 32768; fields 7, 8 unmapped at mid-scale."""
    c = np.full((len(words), 9), 32768, dtype=np.int64)
    c[:, :7] = np.asarray(words, dtype=np.int64) + 32768
    return c.astype(np.uint16)


@pytest.fixture(scope="module")
def stream():
    return simulate("walking", DEVICE, seed=2, ideal=True, scenario_options=dict(walk_s=6.0))


def record_bytes(path, data: bytes, seed: int = 0, finalise: bool = True) -> RecordingWriter:
    w = RecordingWriter(path, load_profile(DEVICE), port="test://imu")
    rng = np.random.default_rng(seed)
    pos = 0
    while pos < len(data):  # chunks of any size, as a serial port delivers them
        n = int(rng.integers(1, 200))
        w.write(data[pos : pos + n])
        pos += n
    if finalise:
        w.finalise()
    return w


def test_encoder_matches_the_independent_oracle(stream):
    from kinetrack.source.emulator import Emission

    em = Emission(
        stream.ticks, stream.data, stream.send_time_s, wire_format="imu28", seq=stream.seq, sensor_id=stream.sensor_id
    )
    assert em.frame_bytes == 28
    assert em.encode() == oracle_encode(stream.ticks, stream.seq, 0, stream.words)


def test_clean_stream_table_equals_what_was_sent(stream, tmp_path):
    raw = oracle_encode(stream.ticks, stream.seq, 0, stream.words)
    record_bytes(tmp_path / "rec", raw)
    r = read_recording(tmp_path / "rec")
    assert r.finalised and not r.decoded_from_raw
    assert r.meta["wire_format"] == "imu28" and r.wire_format == "imu28"
    assert (tmp_path / "rec" / "raw.bin").read_bytes() == raw
    n = len(stream)
    assert r.samples.num_rows == n
    assert r.samples.schema.field("raw_0").type == pa.int16()
    assert "raw_7" not in r.samples.column_names and "clipped_7" not in r.samples.column_names
    np.testing.assert_array_equal(r.words, stream.words)
    np.testing.assert_array_equal(r.raw, oracle_counts(stream.words))
    np.testing.assert_array_equal(r.column("seq"), np.arange(n))
    np.testing.assert_array_equal(r.column("sensor_id"), np.zeros(n))
    np.testing.assert_array_equal(r.column("tick"), stream.ticks.astype(np.int64))
    np.testing.assert_array_equal(r.column("time_s"), stream.ticks.astype(np.int64) / 1e6)
    np.testing.assert_array_equal(r.column("byte_offset"), 28 * np.arange(n))
    qc = r.meta["qc"]
    assert qc["frames"] == n and qc["bytes_in"] == len(raw)
    for counter in ("crc_errors", "lost_frames", "bad_lengths", "bytes_skipped", "seq_resets"):
        assert qc[counter] == 0, counter
    # same SI columns as the thesis table, and an ideal device reads the truth at its samples
    truth = sample(stream.motion, stream.sample_time_s[:, 0])
    sigma = stream.params["sensor"]["acc_noise_g"] * G
    assert np.abs(r.vectors("acc", "m_s2") - truth["acc_m_s2"]).max() < 16 / 32768 * G + 5 * sigma
    gsig = stream.params["sensor"]["gyr_noise_rad_s"]
    assert np.abs(r.vectors("gyr", "rad_s") - truth["gyr_rad_s"]).max() < np.radians(2000 / 32768) + 5 * gsig
    assert np.abs(r.vectors("temp", "c") - stream.truth["temp_c"][:, [0, 0, 0]]).max() < 0.1  # 5σ noise
    # re-calibration from the stored words gives the same numbers
    again = arrays_from_table(r.samples, r.meta, load_profile(DEVICE))
    np.testing.assert_array_equal(again.acc_m_s2, r.vectors("acc", "m_s2"))
    np.testing.assert_array_equal(again.gyr_rad_s, r.vectors("gyr", "rad_s"))


def test_decode_crash_recovery_and_chunks_give_the_same_table(stream, tmp_path):
    raw = oracle_encode(stream.ticks, stream.seq, 0, stream.words)
    record_bytes(tmp_path / "rec", raw)
    live = read_recording(tmp_path / "rec").samples
    decode_recording(tmp_path / "rec", out=tmp_path / "again.parquet", chunk_bytes=1000)
    import pyarrow.parquet as pq

    assert pq.read_table(tmp_path / "again.parquet").equals(live)
    chunks = pa.concat_tables(list(iter_samples(tmp_path / "rec", chunk_rows=97)))
    assert chunks.equals(live)
    # a recorder killed before finalising: the table is rebuilt from raw.bin alone
    w = record_bytes(tmp_path / "crash", raw, finalise=False)
    crashed = read_recording(tmp_path / "crash")
    assert crashed.decoded_from_raw and not crashed.finalised
    assert crashed.samples.equals(live.replace_schema_metadata(crashed.samples.schema.metadata))
    w.finalise()


def test_timestamp_wrap_is_unwrapped(tmp_path):
    n = 40
    time_us = (2**32 - 20 * 5000 + 5000 * np.arange(n)) % 2**32  # wraps after 20 frames
    words = np.tile(np.array([0, 0, 2048, 0, 0, 0, 0], dtype=np.int16), (n, 1))
    record_bytes(tmp_path / "rec", oracle_encode(time_us, np.arange(n), 0, words))
    r = read_recording(tmp_path / "rec")
    np.testing.assert_array_equal(r.column("tick"), time_us)
    np.testing.assert_allclose(np.diff(r.column("time_s")), 0.005, atol=1e-12)
    assert r.meta["qc"]["time_wraps"] == 1
    np.testing.assert_allclose(r.vectors("acc", "m_s2"), np.tile([0, 0, G], (n, 1)), rtol=1e-12)


def flipped_stream(clean: bytes, frame_bytes: int, p: float, seed: int, drop_p: float = 0.0):
    """The emulator's own fault injector, applied in process: (received bytes, flip events)
    or, with `drop_p`, (received bytes, all events)."""
    log, rng, parts = FaultLog(), np.random.default_rng(seed), []
    spec = FaultSpec(flip_p=p, drop_p=drop_p)
    for k in range(len(clean) // frame_bytes):
        off = k * frame_bytes
        b, _ = corrupt_frame(clean[off : off + frame_bytes], off, k, spec, rng, log)
        parts.append(b)
    return b"".join(parts), [e for e in log.events if drop_p > 0 or e["kind"] == "flip"]


def test_bit_flips_are_caught_by_the_crc_and_counted_as_lost(stream, tmp_path):
    clean = oracle_encode(stream.ticks, stream.seq, 0, stream.words)
    received, flips = flipped_stream(clean, 28, 0.05, seed=3)
    flipped = {e["frame"] for e in flips}
    n = len(stream)
    assert len(flipped) >= 20 and (n - 1) not in flipped  # enough flips; a loss at the very end is invisible
    record_bytes(tmp_path / "rec", received)
    r = read_recording(tmp_path / "rec")
    qc = r.meta["qc"]
    # the sequence counter names exactly the frames that were damaged, and no damaged value got in
    intact = np.array(sorted(set(range(n)) - flipped))
    np.testing.assert_array_equal(r.column("seq"), intact)
    np.testing.assert_array_equal(r.words, stream.words[intact])
    np.testing.assert_array_equal(r.column("tick"), stream.ticks[intact].astype(np.int64))
    assert qc["lost_frames"] == len(flipped)
    # every flip after the sync word is a rejected candidate (CRC or an impossible length); a flip
    # inside the sync just hides the frame from the search
    covered = sum(1 for e in flips if e["offset"] % 28 >= 2)
    assert covered >= 1
    assert covered <= qc["crc_errors"] + qc["bad_lengths"] <= covered + len(flips)
    assert qc["bytes_in"] == 28 * qc["frames"] + qc["bytes_skipped"] + qc["pending_bytes"]


def test_dropped_bytes_lose_exactly_their_frames(stream, tmp_path):
    clean = oracle_encode(stream.ticks, stream.seq, 0, stream.words)
    received, events = flipped_stream(clean, 28, 0.02, seed=8, drop_p=0.04)
    assert {e["kind"] for e in events} == {"flip", "drop"}
    damaged = {e["frame"] for e in events}
    n = len(stream)
    assert (n - 1) not in damaged
    record_bytes(tmp_path / "rec", received)
    r = read_recording(tmp_path / "rec")
    intact = np.array(sorted(set(range(n)) - damaged))
    np.testing.assert_array_equal(r.column("seq"), intact)
    np.testing.assert_array_equal(r.words, stream.words[intact])
    qc = r.meta["qc"]
    assert qc["lost_frames"] == len(damaged)
    assert qc["bytes_in"] == len(received) == 28 * qc["frames"] + qc["bytes_skipped"] + qc["pending_bytes"]


def test_the_thesis_format_decodes_the_same_damage_as_wrong_values(tmp_path):
    # Same injector, same probability, thesis packets: data-bit flips pass undetected.
    s = simulate("walking", "thesis-nelson2005", seed=2, scenario_options=dict(walk_s=6.0))
    from kinetrack import _core

    clean = bytes(_core.encode_thesis(s.ticks, s.data))
    received, flips = flipped_stream(clean, 22, 0.05, seed=3)
    w = RecordingWriter(tmp_path / "rec", load_profile("thesis-nelson2005"), port="test://")
    w.write(received)
    w.finalise()
    r = read_recording(tmp_path / "rec")
    # a flip in a 13-bit data field of a packet keeps its framing: decoded, wrong, uncounted
    in_data = [
        e for e in flips if 2 <= e["offset"] % 22 < 20 and (e["offset"] % 2 == 1 or e["bit"] < 5)
    ]  # the low 13 bits of a data word
    assert in_data
    offsets = r.column("byte_offset")
    wrong = 0
    for e in in_data:
        k = e["frame"]
        rows = np.flatnonzero(offsets == 22 * k)
        if rows.size and not np.array_equal(r.raw[rows[0]], s.data[k]):
            wrong += 1
    assert wrong == len(in_data)
    assert r.meta["qc"]["framing_errors"] <= len(flips) - len(in_data)
