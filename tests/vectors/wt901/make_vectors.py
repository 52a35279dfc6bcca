"""Builds the WT901 golden vectors: `<name>.hex` (the bytes) and `<name>.expected.json` (the
samples and counters a decoder must report), by construction — the expectations are written
from what was done to the stream, not by running a decoder. Like tests/vectors/{imu,thesis}, the
packets are packed here with `struct` and a checksum written here (docs/wire-wt901.md), sharing
no code with the device-side encoder (`kinetrack.formats.wt901`) or the decoder (Rust), so the
vectors check both rather than repeat either. The Rust tests and tests/test_wire_wt901.py read
the same files.

    .venv/bin/python tests/vectors/wt901/make_vectors.py
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
RATE_HZ = 100.0
HEADER = 0x55
TYPE_TIME, TYPE_ACC, TYPE_GYR, TYPE_ANGLE, TYPE_MAG = 0x50, 0x51, 0x52, 0x53, 0x54
STATS = (
    "bytes_in",
    "packets",
    "frames",
    "checksum_errors",
    "other_packets",
    "dropped_packets",
    "incomplete_samples",
    "bytes_skipped",
    "bytes_truncated",
    "pending_bytes",
)


def packet(kind: int, words) -> bytes:
    """0x55, type, four little-endian int16 words, then the low byte of the sum of those ten."""
    body = struct.pack("<BB4h", HEADER, kind, *(int(w) for w in words))
    return body + bytes([sum(body) & 0xFF])


def sample_packets(w, a) -> list[bytes]:
    """One sample's acc (xyz, temperature), gyr (xyz, temperature) and angle (roll, pitch, yaw,
    version 0) packets; w = acc xyz, gyr xyz, temperature words."""
    return [
        packet(TYPE_ACC, (w[0], w[1], w[2], w[6])),
        packet(TYPE_GYR, (w[3], w[4], w[5], w[6])),
        packet(TYPE_ANGLE, (a[0], a[1], a[2], 0)),
    ]


def no_header(b: bytes) -> bool:
    return 0x55 not in b


def samples(n: int, seed: int):
    """(words (n, 7), angle (n, 3)): random int16 words whose packets hold no 0x55 after the
    header (so a resynchronisation inside a damaged packet lands on the next header)."""
    rng = np.random.default_rng(seed)
    out_w, out_a = [], []
    while len(out_w) < n:
        w = rng.integers(-32768, 32768, 7)
        a = rng.integers(-32768, 32768, 3)
        pk = sample_packets(w, a)
        if all(no_header(p[1:]) for p in pk):
            out_w.append(w)
            out_a.append(a)
    return np.array(out_w), np.array(out_a)


def write(name: str, description: str, data: bytes, rows: list[dict], **stats) -> None:
    st = dict.fromkeys(STATS, 0)
    st.update(stats)
    st["bytes_in"] = len(data)
    assert st["bytes_in"] == 11 * st["packets"] + st["bytes_skipped"] + st["pending_bytes"], name
    assert st["frames"] == len(rows), name
    (HERE / f"{name}.hex").write_text(
        f"# {description}\n" + "\n".join(data[i : i + 11].hex(" ") for i in range(0, len(data), 11)) + "\n"
    )
    doc = {"name": name, "description": description, "rate_hz": RATE_HZ, "samples": rows, "stats": st}
    (HERE / f"{name}.expected.json").write_text(json.dumps(doc, indent=1) + "\n")


def row(index: int, w, a, offset: int) -> dict:
    return {"index": index, "data": [int(v) for v in w], "angle": [int(v) for v in a], "byte_offset": offset}


def main() -> None:
    W, A = samples(12, seed=901)

    # clean: 12 samples back to back
    data = b"".join(b"".join(sample_packets(w, a)) for w, a in zip(W, A))
    write(
        "clean",
        "12 samples, acc + gyr + angle packets each",
        data,
        [row(i, W[i], A[i], 33 * i) for i in range(12)],
        packets=36,
        frames=12,
    )

    # default content: a time packet before and a magnetometer packet after each sample
    parts, rows, off = [], [], 0
    for i in range(6):
        t = packet(TYPE_TIME, (0x1A0C, 0x0B18, 0x2D0E, 100 * i))
        m = packet(TYPE_MAG, (120, -340, 560, 2500))
        parts += [t, *sample_packets(W[i], A[i]), m]
        rows.append(row(i, W[i], A[i], off + 11))
        off += 55
    write(
        "time_and_mag",
        "6 samples, each between a 0x50 time and a 0x54 magnetometer packet (skipped, counted)",
        b"".join(parts),
        rows,
        packets=30,
        frames=6,
        other_packets=12,
    )

    # a flipped bit in sample 4's gyr packet: that packet fails its checksum; acc and angle of
    # that cycle are dropped; sample 5 keeps index 5
    pk = [sample_packets(w, a) for w, a in zip(W[:8], A[:8])]
    bad = bytearray(pk[4][1])
    bad[5] ^= 0x10
    assert no_header(bytes(bad[1:]))
    pk[4][1] = bytes(bad)
    data = b"".join(b"".join(p) for p in pk)
    write(
        "checksum_error",
        "8 samples; bit 4 of byte 5 of sample 4's gyr packet flipped",
        data,
        [row(i, W[i], A[i], 33 * i) for i in range(8) if i != 4],
        packets=23,
        frames=7,
        checksum_errors=1,
        dropped_packets=2,
        incomplete_samples=1,
        bytes_skipped=11,
    )

    # sample 3's acc packet lost on the link: its gyr and angle packets are dropped
    pk = [sample_packets(w, a) for w, a in zip(W[:6], A[:6])]
    pk[3] = pk[3][1:]
    data = b"".join(b"".join(p) for p in pk)
    offs = [0, 33, 66, None, 121, 154]  # sample 3 is 22 bytes (gyr, angle)
    write(
        "lost_acc",
        "6 samples; sample 3's acc packet missing (11 bytes lost)",
        data,
        [row(i, W[i], A[i], offs[i]) for i in range(6) if i != 3],
        packets=17,
        frames=5,
        dropped_packets=2,
        incomplete_samples=1,
    )

    # sample 2's angle packet lost: its acc and gyr are dropped when sample 3's acc arrives
    pk = [sample_packets(w, a) for w, a in zip(W[:6], A[:6])]
    pk[2] = pk[2][:2]
    data = b"".join(b"".join(p) for p in pk)
    offs = [0, 33, None, 88, 121, 154]
    write(
        "lost_angle",
        "6 samples; sample 2's angle packet missing",
        data,
        [row(i, W[i], A[i], offs[i]) for i in range(6) if i != 2],
        packets=17,
        frames=5,
        dropped_packets=2,
        incomplete_samples=1,
    )

    # joined mid-stream: noise, the last 4 bytes of an acc packet, then a cycle's gyr and angle,
    # then 4 whole samples; the broken first cycle is index 0
    noise = bytes([0x00, 0x13, 0xFE, 0x80, 0x7F])
    head = sample_packets(W[8], A[8])
    data = (
        noise
        + head[0][-4:]
        + head[1]
        + head[2]
        + b"".join(b"".join(sample_packets(w, a)) for w, a in zip(W[:4], A[:4]))
    )
    base = len(noise) + 4 + 22
    write(
        "joined_mid_stream",
        "5 noise bytes, an acc packet's last 4 bytes, a gyr and an angle packet, 4 samples",
        data,
        [row(1 + i, W[i], A[i], base + 33 * i) for i in range(4)],
        packets=14,
        frames=4,
        dropped_packets=2,
        incomplete_samples=1,
        bytes_skipped=9,
    )

    # a header byte followed by a type no WT901 sends, then samples
    data = bytes([0x55, 0x99, 0x01]) + b"".join(b"".join(sample_packets(w, a)) for w, a in zip(W[:3], A[:3]))
    write(
        "unknown_type",
        "0x55 0x99 0x01 (no packet type) before 3 samples",
        data,
        [row(i, W[i], A[i], 3 + 33 * i) for i in range(3)],
        packets=9,
        frames=3,
        bytes_skipped=3,
    )

    # cut: the stream ends 6 bytes into sample 3's gyr packet
    data = (
        b"".join(b"".join(sample_packets(w, a)) for w, a in zip(W[:3], A[:3]))
        + sample_packets(W[3], A[3])[0]
        + sample_packets(W[3], A[3])[1][:6]
    )
    write(
        "truncated",
        "3 samples, then sample 3's acc packet and 6 bytes of its gyr packet",
        data,
        [row(i, W[i], A[i], 33 * i) for i in range(3)],
        packets=10,
        frames=3,
        dropped_packets=1,
        incomplete_samples=1,
        bytes_skipped=6,
        bytes_truncated=6,
    )

    # header bytes inside the data of clean packets are never looked at
    w = np.array([[0x5555, 0x0055, 0x5500, -21931, 85, 21760, 0x5555]])
    a = np.array([[0x5555, 0x5555, 0x5555]])
    data = b"".join(sample_packets(w[0], a[0])) * 2
    write(
        "header_in_data",
        "2 samples whose words are full of 0x55 bytes",
        data,
        [row(0, w[0], a[0], 0), row(1, w[0], a[0], 33)],
        packets=6,
        frames=2,
    )


if __name__ == "__main__":
    main()
