"""The recording format: writer → reader round trip, rebuild from raw bytes, crash recovery and
clear errors for missing, truncated, garbage and unknown-version files. In-process, no pty."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from kinetrack.calibrate import load_profile
from kinetrack.errors import FormatError, KinetrackError
from kinetrack.io.recording import FORMAT_NAME, FORMAT_VERSION, decode_recording, read_events, read_recording
from kinetrack.io.recording_chunks import recording_qc
from kinetrack.io.recording_writer import RecordingWriter

PROFILE = "thesis-nelson2005"


def oracle_encode(ticks: np.ndarray, data: np.ndarray) -> bytes:
    """Table 5.1 by hand: big-endian u16 tick, nine fields, 0xFFFF."""
    a = np.empty((len(ticks), 11), dtype=">u2")
    a[:, 0] = ticks
    a[:, 1:10] = data
    a[:, 10] = 0xFFFF
    return a.tobytes()


def packets(n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    ticks = (np.cumsum(rng.integers(13, 21, n)) % 65536).astype(np.uint16)
    data = rng.integers(3500, 4700, (n, 9)).astype(np.uint16)
    return ticks, data


def write_recording(path: Path, raw: bytes, finalise: bool = True, seed: int = 0) -> RecordingWriter:
    w = RecordingWriter(path, load_profile(PROFILE), port="test://", placement="lower_back", subject="S07")
    rng = np.random.default_rng(seed)
    i = 0
    while i < len(raw):  # odd chunk sizes: packets split across reads
        n = int(rng.integers(1, 97))
        w.write(raw[i : i + n])
        w.tick()
        i += n
    if finalise:
        w.finalise()
    return w


@pytest.fixture()
def rec(tmp_path):
    ticks, data = packets(700)
    raw = oracle_encode(ticks, data)
    path = tmp_path / "rec"
    write_recording(path, raw)
    return path, ticks, data, raw


def test_round_trip_keeps_every_packet_and_byte(rec):
    path, ticks, data, raw = rec
    assert (path / "raw.bin").read_bytes() == raw
    r = read_recording(path)
    assert r.finalised and not r.decoded_from_raw
    assert r.samples.num_rows == len(ticks)
    np.testing.assert_array_equal(r.column("tick"), ticks.astype(np.int64))
    np.testing.assert_array_equal(r.raw, data)
    np.testing.assert_array_equal(r.column("byte_offset"), 22 * np.arange(len(ticks)))
    # calibrated columns are the profile's own conversion of the same counts
    cal = load_profile(PROFILE).apply(data)
    np.testing.assert_allclose(r.vectors("acc", "m_s2"), np.asarray(cal.acc_m_s2))
    np.testing.assert_allclose(r.vectors("gyr", "rad_s"), np.asarray(cal.gyr_rad_s))
    np.testing.assert_allclose(r.vectors("temp", "c"), np.asarray(cal.temp_c))
    # time comes from the tick: differences are tick differences / 512 Hz
    np.testing.assert_allclose(np.diff(r.column("time_s")), np.diff(r.column("tick_unwrapped")) / 512.0)


def test_meta_describes_the_session(rec):
    path, ticks, _, raw = rec
    meta = json.loads((path / "meta.json").read_text())
    assert meta["format"] == FORMAT_NAME and meta["version"] == FORMAT_VERSION
    assert meta["finalised"] is True
    assert meta["placement"] == "lower_back" and meta["subject"] == "S07"
    assert meta["device"] == PROFILE
    assert meta["profile"] == load_profile(PROFILE).to_dict()
    assert meta["start_time_utc"].endswith("Z") and meta["stop_time_utc"] >= meta["start_time_utc"]
    assert meta["raw_bytes"] == len(raw)
    assert meta["qc"]["frames"] == len(ticks)
    assert meta["qc"]["framing_errors"] == 0


def test_events_map_byte_offsets_to_host_time(rec):
    path, _, _, raw = rec
    events = read_events(path)
    kinds = [e["event"] for e in events]
    assert kinds[0] == "session_start" and kinds[-1] == "session_stop"
    rx = [e for e in events if e["event"] == "rx"]
    # contiguous coverage of raw.bin, host time non-decreasing
    assert rx[0]["offset"] == 0
    for a, b in zip(rx, rx[1:]):
        assert b["offset"] == a["offset"] + a["length"]
        assert b["first_host_s"] >= a["last_host_s"]
    assert rx[-1]["offset"] + rx[-1]["length"] == len(raw)


def test_decode_rebuilds_the_same_table_in_small_chunks(rec, tmp_path):
    path, *_ = rec
    live = pq.read_table(path / "samples.parquet")
    out = tmp_path / "rebuilt.parquet"
    summary = decode_recording(path, out, chunk_bytes=333)
    assert summary["rows"] == live.num_rows
    assert pq.read_table(out).equals(live)
    # rebuilding in place gives the same table too, and the recording still reads
    (path / "samples.parquet").unlink()
    decode_recording(path)
    assert pq.read_table(path / "samples.parquet").equals(live)
    assert read_recording(path).samples.equals(live)


def test_resync_after_garbage_between_packets(tmp_path):
    ticks, data = packets(50)
    clean = oracle_encode(ticks, data)
    # 0xFF bytes inside the junk mimic a false sync
    raw = clean[: 22 * 20] + b"\xff\xff\x00\x13\xff" + clean[22 * 20 :]
    path = tmp_path / "rec"
    write_recording(path, raw)
    r = read_recording(path)
    np.testing.assert_array_equal(r.column("tick"), ticks.astype(np.int64))
    offsets = r.column("byte_offset")
    assert offsets[20] == 22 * 20 + 5
    assert r.meta["qc"]["framing_errors"] >= 1
    assert r.meta["qc"]["bytes_skipped"] == 5


def test_crashed_recording_is_read_from_raw(tmp_path):
    ticks, data = packets(300)
    raw = oracle_encode(ticks, data)
    path = tmp_path / "rec"
    write_recording(path, raw[:-7], finalise=False)  # a crash mid-packet, never finalised
    assert not (path / "samples.parquet").exists()
    r = read_recording(path)
    assert not r.finalised and r.decoded_from_raw
    np.testing.assert_array_equal(r.column("tick"), ticks[:-1].astype(np.int64))
    summary = decode_recording(path)
    assert summary["rows"] == len(ticks) - 1
    meta = json.loads((path / "meta.json").read_text())
    assert meta["recovered"] is True and meta["finalised"] is False


def test_events_with_a_cut_last_line_are_readable(rec):
    path, *_ = rec
    with open(path / "events.jsonl", "ab") as f:
        f.write(b'{"event": "rx", "offs')
    assert read_events(path)[-1]["event"] == "session_stop"


# -- errors ------------------------------------------------------------------------------


def test_missing_path(tmp_path):
    with pytest.raises(FormatError, match="does not exist"):
        read_recording(tmp_path / "nope")


def test_garbage_directory(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(FormatError, match="not a kinetrack recording"):
        read_recording(tmp_path)


def test_a_file_is_not_a_recording(tmp_path):
    f = tmp_path / "x.bin"
    f.write_bytes(b"\x00" * 10)
    with pytest.raises(FormatError, match="not a recording directory"):
        read_recording(f)


def test_truncated_meta(rec):
    path, *_ = rec
    text = (path / "meta.json").read_text()
    (path / "meta.json").write_text(text[: len(text) // 2])
    with pytest.raises(FormatError, match="truncated or not JSON"):
        read_recording(path)


def test_wrong_format_and_unknown_version(rec):
    path, *_ = rec
    meta = json.loads((path / "meta.json").read_text())
    (path / "meta.json").write_text(json.dumps({**meta, "version": 99}))
    with pytest.raises(FormatError, match="unknown kinetrack-recording version 99"):
        read_recording(path)
    (path / "meta.json").write_text(json.dumps({**meta, "format": "something-else"}))
    with pytest.raises(FormatError, match="not a kinetrack-recording"):
        read_recording(path)


def test_truncated_raw(rec):
    path, *_ = rec
    raw = (path / "raw.bin").read_bytes()
    before = (path / "samples.parquet").read_bytes()
    (path / "raw.bin").write_bytes(raw[:1000])
    # Readers go on: the verified table of all the bytes is still the recording's samples.
    r = read_recording(path)
    assert not r.decoded_from_raw and r.samples.num_rows == 700
    assert recording_qc(path)["truncated"]["missing_bytes"] == len(raw) - 1000
    with pytest.raises(FormatError, match="raw.bin is truncated: 1000 bytes"):
        decode_recording(path)  # never rebuilds the table from fewer bytes
    assert (path / "samples.parquet").read_bytes() == before  # nothing lost


def test_truncated_raw_of_an_unfinalised_recording(tmp_path):
    ticks, data = packets(200)
    path = tmp_path / "rec"
    w = write_recording(path, oracle_encode(ticks, data), finalise=False)
    w.tick(force=True)  # the arrivals are now logged in events.jsonl
    os.truncate(path / "raw.bin", 100)
    r = read_recording(path)  # what is left is read (4 whole frames of the 100 bytes)
    assert r.decoded_from_raw and r.samples.num_rows == 4
    cut = recording_qc(path)["truncated"]
    assert cut["per"] == "events.jsonl" and cut["expected_bytes"] == 4400 and cut["raw_bytes"] == 100
    assert "events.jsonl logged 4400 received" in cut["message"]


def test_truncated_parquet_costs_nothing(rec):
    path, ticks, *_ = rec
    p = path / "samples.parquet"
    p.write_bytes(p.read_bytes()[:300])
    r = read_recording(path)  # the manifest no longer matches: the samples come from raw.bin
    assert r.decoded_from_raw and r.samples.num_rows == 700
    np.testing.assert_array_equal(r.column("tick"), ticks.astype(np.int64))
    decode_recording(path)  # and the raw bytes bring the table back, manifest updated
    r = read_recording(path)
    assert not r.decoded_from_raw and r.samples.num_rows == 700


def test_a_flipped_bit_in_the_table_is_never_used(rec):
    """Page checksums and the manifest: a table changed in place is replaced by raw.bin's."""
    path, ticks, *_ = rec
    p = path / "samples.parquet"
    clean = read_recording(path).samples
    data = bytearray(p.read_bytes())
    for k, at in enumerate(range(64, len(data) - 64, max(1, (len(data) - 128) // 10))):
        d = bytearray(data)
        d[at] ^= 1 << (k % 8)
        p.write_bytes(bytes(d))
        assert read_recording(path).samples.equals(clean), f"flip at byte {at}"
    p.write_bytes(bytes(data))
    (path / "manifest.json").unlink()  # an older recording: page checksums alone guard it
    from kinetrack.io.recording_chunks import iter_samples

    d = bytearray(data)
    d[len(d) // 2] ^= 0x10
    p.write_bytes(bytes(d))
    assert pa.concat_tables(list(iter_samples(path))).equals(clean)


def test_manifest_records_the_raw_bytes(rec):
    from kinetrack.io.manifest import verify

    path, *_ = rec
    assert verify(path)["status"] == "verified"
    with open(path / "raw.bin", "ab") as f:
        f.write(b"garbage")
    v = verify(path)
    assert v["status"] == "damaged" and "7 bytes appended" in v["files"]["raw.bin"]


def test_garbage_raw_does_not_replace_a_table(rec):
    path, *_ = rec
    before = (path / "samples.parquet").read_bytes()
    rng = np.random.default_rng(3)
    junk = rng.integers(0, 256, 5000, dtype=np.uint8).tobytes()
    meta = json.loads((path / "meta.json").read_text())
    (path / "raw.bin").write_bytes(junk)
    (path / "meta.json").write_text(json.dumps({**meta, "raw_bytes": len(junk)}))
    (path / "events.jsonl").write_text("")
    with pytest.raises(FormatError, match="not one thesis22 packet"):
        decode_recording(path)
    assert (path / "samples.parquet").read_bytes() == before
    assert not list(path.glob("*.decoding"))


def test_writer_refuses_a_non_empty_directory(rec):
    path, *_ = rec
    before = (path / "raw.bin").read_bytes()
    with pytest.raises(KinetrackError, match="already exists and is not empty"):
        RecordingWriter(path, load_profile(PROFILE), port="test://")
    assert (path / "raw.bin").read_bytes() == before


def test_decode_works_chunk_by_chunk(rec, tmp_path):
    # Each raw chunk becomes its own row group: the table is never assembled in memory.
    path, ticks, *_ = rec
    out = tmp_path / "chunked.parquet"
    decode_recording(path, out, chunk_bytes=22 * 100)
    f = pq.ParquetFile(out)
    assert f.metadata.num_rows == len(ticks)
    assert f.metadata.num_row_groups == 7
    assert f.schema_arrow.metadata[b"kinetrack.format"] == FORMAT_NAME.encode()
