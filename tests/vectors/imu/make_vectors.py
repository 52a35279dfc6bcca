"""Writes the framed-IMU golden vectors (docs/wire-imu.md): `<name>.hex` and
`<name>.expected.json`. Run from anywhere: `python make_vectors.py`.

Like tests/vectors/thesis, the expected frames come from construction: each vector is built from
known samples and a known edit of the bytes; the expected frames are the samples the edit left
intact, at the offsets the edit moved them to; the counters are written out by hand with the
reasoning next to each. Only `struct` and a bitwise CRC written here are used, so this file
shares no code with the firmware (C) or the decoder (Rust).

Decoder rules the counters follow (docs/wire-imu.md, "Decoding"): a candidate is a sync pair
A5 5A; its length byte L must satisfy 9 <= L <= 255 and L odd (9 + 2n), else it is rejected
(`bad_lengths`); with 3 + L + 2 bytes in hand the CRC is checked (`crc_errors` on mismatch);
after any rejection exactly one byte is skipped and the search goes on. A frame with a valid
CRC but an unknown version or kind is skipped whole (`unknown_frames`) but its sequence
number still counts. `lost_frames` sums (seq - previous seq - 1) over forward steps.
"""

from __future__ import annotations

import struct
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from vector_files import counters, write_vectors  # noqa: E402  (tests/vectors/vector_files.py)

FRAME_LEN = 28
SYNC = b"\xa5\x5a"


def crc16_ccitt_false(data: bytes) -> int:
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


assert crc16_ccitt_false(b"123456789") == 0x29B1  # the catalogued check value


def frame_bytes(seq: int, time_us: int, sensor_id: int, data: list[int], version: int = 1, kind: int = 1) -> bytes:
    body = struct.pack(">BHIBB", version, seq, time_us, sensor_id, kind) + struct.pack(f">{len(data)}h", *data)
    covered = bytes([len(body)]) + body
    return SYNC + covered + struct.pack(">H", crc16_ccitt_false(covered))


def fields(i: int, salt: int = 0) -> list[int]:
    """Seven int16 words for sample i (acc xyz, gyr xyz, temp), sign-mixed."""
    out = []
    for k in range(7):
        v = (i * 7919 + k * 3301 + salt * 131 + 977) % 65536
        out.append(v - 65536 if v >= 32768 else v)
    return out


def plain(seq: int, time_us: int, sensor_id: int, i: int) -> tuple[bytes, list[int]]:
    """A frame with no 0xA5 byte after its sync, so a resync over it skips exactly its bytes
    (the counts below rely on that); the salt is bumped until that holds."""
    for salt in range(1000):
        d = fields(i, salt)
        b = frame_bytes(seq, time_us, sensor_id, d)
        if 0xA5 not in b[1:]:
            return b, d
    raise AssertionError("no plain frame found")


class Stream:
    def __init__(self, seqs, times, sensors=None, first=0):
        sensors = sensors or [0] * len(seqs)
        self.meta = list(zip(seqs, times, sensors))
        self.parts, self.data = [], []
        for i, (q, t, s) in enumerate(self.meta):
            b, d = plain(q, t, s, first + i)
            self.parts.append(b)
            self.data.append(d)

    def frames(self, lost=(), offsets=None, wraps_at=None):
        """Expected frames; offsets[i] overrides the clean offset 28 i; wraps_at = index from
        which time_us_unwrapped carries one 2^32 wrap."""
        out = []
        for i, ((q, t, s), d) in enumerate(zip(self.meta, self.data)):
            if i in lost:
                continue
            off = offsets[i] if offsets and i in offsets else FRAME_LEN * i
            tu = t + (1 << 32 if wraps_at is not None and i >= wraps_at else 0)
            out.append({"byte_offset": off, "seq": q, "time_us": t, "time_us_unwrapped": tu, "sensor_id": s, "data": d})
        return out


COUNTERS = (
    "bytes_in",
    "frames",
    "crc_errors",
    "bad_lengths",
    "unknown_frames",
    "lost_frames",
    "duplicate_frames",
    "seq_resets",
    "time_wraps",
    "bytes_skipped",
    "bytes_truncated",
    "pending_bytes",
)


def stats(n_bytes, frames, **kw):
    return counters(COUNTERS, FRAME_LEN, n_bytes, frames, **kw)


VECTORS = []


def vector(name, description, data, frames, st):
    assert st["frames"] == len(frames)
    for f in frames:  # each expected frame really is at its offset
        assert data[f["byte_offset"] : f["byte_offset"] + FRAME_LEN] == frame_bytes(
            f["seq"], f["time_us"], f["sensor_id"], f["data"]
        ), (name, f["byte_offset"])
    VECTORS.append((name, description, data, frames, st))


def times(n, start=1000, step=5000):
    return [start + step * i for i in range(n)]


def assert_crc_fails(window: bytes):
    """A false candidate must really fail its CRC (else the vector would be wrong)."""
    L = window[2]
    covered = window[2 : 3 + L]
    got = struct.unpack(">H", window[3 + L : 5 + L])[0]
    assert crc16_ccitt_false(covered) != got


def build():
    # --- clean -------------------------------------------------------------------------------
    s = Stream(range(10), times(10))
    b = b"".join(s.parts)
    vector("clean", "10 frames, seq 0..9, time 1000 + 5000 i us (200 Hz), sensor 0.", b, s.frames(), stats(len(b), 10))

    seqs = [(65533 + i) % 65536 for i in range(8)]
    t = [((1 << 32) - 12000 + 5000 * i) % (1 << 32) for i in range(8)]
    s = Stream(seqs, t)
    b = b"".join(s.parts)
    vector(
        "wraps",
        "8 frames; seq 65533.. wraps 65535 -> 0 (not a loss); time_us passes 2^32 "
        "between frames 2 and 3: one time wrap, unwrapped time continues.",
        b,
        s.frames(wraps_at=3),
        stats(len(b), 8, time_wraps=1),
    )

    sensors = [i % 3 for i in range(12)]
    t = [1000 + 1000 * (i // 3) for i in range(12)]
    s = Stream(range(12), t, sensors)
    b = b"".join(s.parts)
    vector(
        "multi_sensor",
        "12 frames from three sensors (ids 0, 1, 2) sampled together at 1 kHz; one sequence counter for the link.",
        b,
        s.frames(),
        stats(len(b), 12),
    )

    # sync patterns inside the data: a locked decoder never looks at them
    t = times(8)
    parts, data = [], []
    for i in range(8):
        d = fields(i)
        d[0] = struct.unpack(">h", b"\xa5\x5a")[0]
        d[1] = struct.unpack(">h", b"\x17\x01")[0]
        parts.append(frame_bytes(i, t[i], 0, d))
        data.append(d)
    b = b"".join(parts)
    fr = [
        {"byte_offset": 28 * i, "seq": i, "time_us": t[i], "time_us_unwrapped": t[i], "sensor_id": 0, "data": data[i]}
        for i in range(8)
    ]
    vector(
        "sync_in_data",
        "8 frames whose acc x, y read A5 5A 17 01 (a false sync with a valid "
        "length in every frame): all decoded, no errors.",
        b,
        fr,
        stats(len(b), 8),
    )

    # --- damage: always at frame 6 of 12 ----------------------------------------------------
    s = Stream(range(12), times(12))
    parts = list(s.parts)
    f = bytearray(parts[6])
    f[15] ^= 0x04
    parts[6] = bytes(f)
    b = b"".join(parts)
    vector(
        "bitflip_data",
        "12 frames; bit 2 of frame 6's acc y low byte flipped (undetectable "
        "in the thesis format). CRC mismatch: one crc error, its 28 bytes skipped one by one, "
        "one lost frame (seq 5 -> 7).",
        b,
        s.frames({6}),
        stats(len(b), 11, crc_errors=1, bytes_skipped=28, lost_frames=1),
    )

    s = Stream(range(12), times(12))
    parts = list(s.parts)
    f = bytearray(parts[6])
    f[27] ^= 0x80
    parts[6] = bytes(f)
    b = b"".join(parts)
    vector(
        "bitflip_crc",
        "12 frames; the top bit of frame 6's CRC low byte flipped: one crc error, 28 skipped, one lost frame.",
        b,
        s.frames({6}),
        stats(len(b), 11, crc_errors=1, bytes_skipped=28, lost_frames=1),
    )

    s = Stream(range(12), times(12))
    parts = list(s.parts)
    rest = parts[6][:10] + parts[6][14:]
    assert_crc_fails(rest + parts[7])
    parts[6] = rest
    b = b"".join(parts)
    vector(
        "dropped_bytes",
        "12 frames; bytes 10..13 of frame 6 dropped (24 left). Its candidate "
        "reads 4 bytes of frame 7 and fails the CRC; frame 7 is found 4 bytes early. One crc "
        "error, 24 skipped, one lost.",
        b,
        s.frames({6}, offsets={i: 28 * i - 4 for i in range(7, 12)}),
        stats(len(b), 11, crc_errors=1, bytes_skipped=24, lost_frames=1),
    )

    s = Stream(range(12), times(12))
    parts = list(s.parts)
    parts[6] = parts[6][:13] + b"\x11\x22\x33" + parts[6][13:]
    b = b"".join(parts)
    vector(
        "inserted_bytes",
        "12 frames; 3 bytes (11 22 33) inserted after byte 12 of frame 6. "
        "One crc error, 31 skipped, one lost; frame 7 found 3 bytes late.",
        b,
        s.frames({6}, offsets={i: 28 * i + 3 for i in range(7, 12)}),
        stats(len(b), 11, crc_errors=1, bytes_skipped=31, lost_frames=1),
    )

    s = Stream(range(16), times(16))
    parts = list(s.parts)
    f = bytearray(parts[6])
    f[2] = 201
    parts[6] = bytes(f)
    b = b"".join(parts)
    assert_crc_fails(b[28 * 6 :])
    vector(
        "length_long",
        "16 frames; frame 6's length byte 23 -> 201 (a valid-looking length). "
        "The candidate waits for 206 bytes, fails the CRC, and the search resumes one byte on: "
        "frames 7..15 are still found. One crc error, 28 skipped, one lost.",
        b,
        s.frames({6}),
        stats(len(b), 15, crc_errors=1, bytes_skipped=28, lost_frames=1),
    )

    s = Stream(range(12), times(12))
    parts = list(s.parts)
    f = bytearray(parts[6])
    f[2] = 8
    parts[6] = bytes(f)
    b = b"".join(parts)
    vector(
        "length_short",
        "12 frames; frame 6's length byte 23 -> 8 (below the 9-byte minimum): "
        "rejected at once, one bad length, 28 skipped, one lost.",
        b,
        s.frames({6}),
        stats(len(b), 11, bad_lengths=1, bytes_skipped=28, lost_frames=1),
    )

    # a damaged frame holding a false sync: the false candidate overlaps frame 6 and must not
    # hide it
    s = Stream(range(12), times(12))
    parts = list(s.parts)
    d = list(s.data[5])
    d[3] = struct.unpack(">h", b"\xa5\x5a")[0]
    d[4] = struct.unpack(">h", b"\x17\x01")[0]
    f = bytearray(frame_bytes(5, s.meta[5][1], 0, d))
    assert f.count(0xA5) == 2  # the sync and the false one at offset 18
    f[13] ^= 0x01
    parts[5] = bytes(f)
    b = b"".join(parts)
    assert_crc_fails(b[28 * 5 + 18 :])
    vector(
        "false_sync_in_damaged",
        "12 frames; frame 5 carries A5 5A 17 01 in gyr x, y and has "
        "a flipped bit. Its own candidate fails the CRC; so does the false one at its byte "
        "18, which reads into frame 6; frame 6 is found at its true offset. Two crc errors, "
        "28 skipped, one lost.",
        b,
        s.frames({5}),
        stats(len(b), 11, crc_errors=2, bytes_skipped=28, lost_frames=1),
    )

    # --- garbage and truncation -------------------------------------------------------------
    garbage = bytes([0x00, 0xA5, 0x5A, 0x08, 0xA5, 0x5A, 0x17, 0x01, 0x02, 0x03, 0x7E])
    s = Stream(range(8), times(8))
    b = garbage + b"".join(s.parts)
    assert_crc_fails(b[4:])
    vector(
        "garbage_prefix",
        "11 garbage bytes (00 A5 5A 08 A5 5A 17 01 02 03 7E): a false sync "
        "with a bad length, then one with length 23 that fails the CRC; then 8 frames. One bad "
        "length, one crc error, 11 skipped.",
        b,
        s.frames(offsets={i: 11 + 28 * i for i in range(8)}),
        stats(len(b), 8, bad_lengths=1, crc_errors=1, bytes_skipped=11),
    )

    s = Stream(range(9), times(9))
    b = b"".join(s.parts[:8]) + s.parts[8][:15]
    vector(
        "truncated_end",
        "8 frames, then the first 15 bytes of a 9th: the stream ended, so "
        "15 bytes truncated (skipped at finish), no crc error.",
        b,
        s.frames({8}),
        stats(len(b), 8, bytes_skipped=15, bytes_truncated=15),
    )

    # --- sequence bookkeeping ---------------------------------------------------------------
    seqs = [0, 1, 2, 3, 4, 8, 9, 10, 11]
    s = Stream(seqs, [1000 + 5000 * q for q in seqs])
    b = b"".join(s.parts)
    vector(
        "lost_frames",
        "9 intact frames, seq 0..4 then 8..11: three frames lost on the link before this decoder (seq 4 -> 8).",
        b,
        s.frames(),
        stats(len(b), 9, lost_frames=3),
    )

    seqs = [0, 1, 2, 3, 3, 4, 5]
    s = Stream(seqs, [1000 + 5000 * q for q in seqs])
    b = b"".join(s.parts)
    vector(
        "duplicate",
        "7 frames; seq 3 sent twice (same bytes): one duplicate, both decoded, no loss.",
        b,
        s.frames(),
        stats(len(b), 7, duplicate_frames=1),
    )

    seqs = [100, 101, 102, 103, 0, 1, 2]
    s = Stream(seqs, [1000 + 5000 * i for i in range(4)] + [1000 + 5000 * i for i in range(3)])
    b = b"".join(s.parts)
    vector(
        "seq_reset",
        "7 frames; seq 100..103, then the device restarts at seq 0 (a step "
        "back): one sequence reset, not counted as loss; time steps back, not a wrap.",
        b,
        s.frames(),
        stats(len(b), 7, seq_resets=1),
    )

    s = Stream(range(8), times(8))
    parts = list(s.parts)
    body = struct.pack(">BHIBB", 2, 4, 999, 0, 1) + struct.pack(">9h", *range(9))
    v2 = SYNC + bytes([len(body)]) + body
    v2 += struct.pack(">H", crc16_ccitt_false(v2[2:]))
    assert len(v2) == 32 and v2[2] == 27
    seqs = [0, 1, 2, 3, 5, 6, 7, 8]
    s = Stream(seqs, times(8))
    parts = list(s.parts)
    b = b"".join(parts[:4]) + v2 + b"".join(parts[4:])
    vector(
        "unknown_version",
        "4 frames, a 32-byte version-2 frame (length 27, valid CRC, seq 4), "
        "then 4 frames seq 5..8: the v2 frame is skipped whole using its length (one unknown "
        "frame, 32 skipped) and its seq counts, so nothing is lost.",
        b,
        s.frames(offsets={i: 28 * i + 32 for i in range(4, 8)}),
        stats(len(b), 8, unknown_frames=1, bytes_skipped=32),
    )


def main() -> None:
    build()
    write_vectors(HERE, VECTORS, FRAME_LEN)


if __name__ == "__main__":
    main()
