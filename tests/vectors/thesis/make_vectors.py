"""Writes the thesis-packet golden vectors: `<name>.hex` (the bytes) and `<name>.expected.json`
(what a correct decoder must report). Run from anywhere: `python make_vectors.py`.

The expected frames come from construction, not from a decoder: each vector is built from known
samples (tick, nine fields) and a known edit of the bytes, and the expected frames are the
samples whose bytes the edit left intact and confirmable, at the offsets the edit moved them
to. The expected counters are written out by hand, with the reasoning next to each (see
README.md). Only `struct` is used to lay out bytes, so this file shares no code with kinetrack.
"""

from __future__ import annotations

import struct
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from vector_files import counters, write_vectors  # noqa: E402  (tests/vectors/vector_files.py)

FRAME_LEN = 22


def fields(i: int) -> list[int]:
    """Nine 13-bit values for sample i, none with a low byte 0xFF (vectors add those on purpose)."""
    out = []
    for k in range(9):
        v = (i * 1237 + k * 2903 + 311) % 0x2000
        if v & 0xFF == 0xFF:
            v ^= 1
        out.append(v)
    return out


def frame_bytes(tick: int, data: list[int]) -> bytes:
    assert 0 <= tick <= 0xFFFF and all(0 <= v <= 0x1FFF for v in data)
    return struct.pack(">11H", tick, *data, 0xFFFF)


class Stream:
    """Samples with unwrapped ticks, their bytes, and the bookkeeping of which survive."""

    def __init__(self, unwrapped: list[int], data: list[list[int]] | None = None):
        self.unwrapped = list(unwrapped)
        self.data = data if data is not None else [fields(i) for i in range(len(unwrapped))]
        self.parts = [frame_bytes(u % 65536, d) for u, d in zip(self.unwrapped, self.data)]

    def frames(self, lost: set[int], shift: dict[int, int] | None = None, start: int = 0):
        """Expected frames: every sample not in `lost`; offset = its clean offset + start +
        the byte shift the edits introduced before it (`shift[i]` applies from sample i on)."""
        shift = shift or {}
        out, delta = [], start
        for i, (u, d) in enumerate(zip(self.unwrapped, self.data)):
            delta += shift.get(i, 0)
            if i in lost:
                continue
            out.append({"byte_offset": FRAME_LEN * i + delta, "tick": u % 65536, "tick_unwrapped": u, "data": d})
        return out


def ticks(n: int, start: int = 1000, step: int = 17) -> list[int]:
    return [start + step * i for i in range(n)]


COUNTERS = (
    "bytes_in",
    "frames",
    "framing_errors",
    "bytes_skipped",
    "bytes_truncated",
    "tick_wraps",
    "gaps",
    "missing_frames",
    "duplicate_ticks",
    "tick_outliers",
    "pending_bytes",
    "frames_dropped",
)


def stats(n_bytes: int, frames: int, **kw: int) -> dict[str, int]:
    return counters(COUNTERS, FRAME_LEN, n_bytes, frames, **kw)


VECTORS: list[tuple[str, str, bytes, list, dict]] = []


def vector(name: str, description: str, data: bytes, frames: list, st: dict) -> None:
    assert st["frames"] == len(frames)
    VECTORS.append((name, description, data, frames, st))


def build() -> None:
    # --- clean streams -----------------------------------------------------------------------
    data = [fields(i) for i in range(8)]
    data[0] = [0] * 9
    data[1] = [0x1FFF] * 9
    s = Stream(ticks(8), data)
    b = b"".join(s.parts)
    vector(
        "clean",
        "8 clean frames, ticks 1000 + 17 i; frame 0 all zero, frame 1 all 0x1FFF.",
        b,
        s.frames(set()),
        stats(len(b), 8),
    )

    s = Stream(ticks(8, start=65535 - 3 * 17))
    b = b"".join(s.parts)
    vector(
        "tick_wrap",
        "8 frames whose tick passes 0xFFFF (frame 3) and wraps to 16 (frame 4): "
        "one wrap, unwrapped ticks continue 65484 + 17 i.",
        b,
        s.frames(set()),
        stats(len(b), 8, tick_wraps=1),
    )

    data = [fields(i) for i in range(8)]
    for i, d in enumerate(data):
        d[8] = 0x1FFF if i % 2 else 0x00FF
    s = Stream(ticks(8), data)
    b = b"".join(s.parts)
    vector(
        "ff_before_sync",
        "8 frames whose last field (yaw temperature) has low byte 0xFF, so FF FF FF precedes every frame boundary.",
        b,
        s.frames(set()),
        stats(len(b), 8),
    )

    s = Stream(ticks(8, start=0xFF00))
    b = b"".join(s.parts)
    vector(
        "ff_after_sync",
        "8 frames with ticks 0xFF00 + 17 i: the tick high byte 0xFF follows every sync (FF FF FF at each boundary).",
        b,
        s.frames(set()),
        stats(len(b), 8),
    )

    data = [fields(i) for i in range(8)]
    for d in data:
        d[8] = 0x1FFF
    s = Stream(ticks(8, start=0xFFFF - 4 * 17), data)
    b = b"".join(s.parts)
    vector(
        "ff_runs",
        "8 frames, ticks 0xFFBB + 17 i (frame 4 has tick 0xFFFF, then wrap), last "
        "field 0x1FFF: runs of five 0xFF bytes across boundaries.",
        b,
        s.frames(set()),
        stats(len(b), 8, tick_wraps=1),
    )

    # --- truncation --------------------------------------------------------------------------
    s = Stream(ticks(9))
    b = b"".join(s.parts[:8]) + s.parts[8][:13]
    vector(
        "truncated_end",
        "8 frames then the first 13 bytes of a 9th: 13 bytes truncated, no framing error (the stream just ended).",
        b,
        s.frames({8}),
        stats(len(b), 8, bytes_skipped=13, bytes_truncated=13),
    )

    s = Stream(ticks(12))
    b = b"".join(s.parts[:6]) + s.parts[6][:11] + b"".join(s.parts[7:])
    vector(
        "truncated_middle",
        "12 frames; frame 6 cut after 11 bytes. Frame 7's preceding "
        "sync is gone, so it is confirmed by frame 8 (look-ahead). One framing error, 11 "
        "bytes skipped; tick step 34 from frame 5 to 7 is one gap with one missing frame.",
        b,
        s.frames({6}, shift={7: -11}),
        stats(len(b), 11, framing_errors=1, bytes_skipped=11, gaps=1, missing_frames=1),
    )

    # --- garbage before the first frame ------------------------------------------------------
    s = Stream(ticks(9, start=983))
    b = s.parts[0][13:] + b"".join(s.parts[1:])
    vector(
        "garbage_prefix_partial",
        "The stream starts 13 bytes into a packet (port opened "
        "mid-packet): 9 bytes of its tail, then 8 frames; the first is anchored by the tail's "
        "sync. One framing error, 9 bytes skipped.",
        b,
        s.frames({0}, shift={1: -13}),
        stats(len(b), 8, framing_errors=1, bytes_skipped=9),
    )

    garbage = bytes([0x00, 0xFF, 0xFF, 0x13, 0xFF, 0x7E, 0xFF, 0xFF])
    s = Stream(ticks(8))
    b = garbage + b"".join(s.parts)
    vector(
        "garbage_prefix",
        "8 garbage bytes (00 FF FF 13 FF 7E FF FF, false syncs included), "
        "then 8 frames. One framing error, 8 bytes skipped.",
        b,
        s.frames(set(), start=len(garbage)),
        stats(len(b), 8, framing_errors=1, bytes_skipped=8),
    )

    # --- damage inside the stream (always at frame 6 of 12: the gap detector is warmed up) ---
    s = Stream(ticks(12))
    parts = list(s.parts)
    f = bytearray(parts[6])
    f[6] ^= 0x80
    parts[6] = bytes(f)
    b = b"".join(parts)
    vector(
        "bitflip_high",
        "12 frames; bit 7 of frame 6's y-acc high byte flipped (> 0x1F). "
        "Frame 6 rejected, frame 7 anchored by frame 6's intact sync. One framing error, 22 "
        "skipped, one gap (one frame missing).",
        b,
        s.frames({6}),
        stats(len(b), 11, framing_errors=1, bytes_skipped=22, gaps=1, missing_frames=1),
    )

    s = Stream(ticks(12))
    parts = list(s.parts)
    f = bytearray(parts[3])
    f[3] ^= 0x01
    parts[3] = bytes(f)
    b = b"".join(parts)
    expected = s.frames(set())
    expected[3]["data"][0] ^= 0x01
    vector(
        "bitflip_low_undetectable",
        "12 frames; bit 0 of frame 3's yaw-rate low byte flipped. "
        "The format has no checksum: the frame decodes, with the wrong value.",
        b,
        expected,
        stats(len(b), 12),
    )

    s = Stream(ticks(12))
    parts = list(s.parts)
    parts[6] = parts[6][:8] + parts[6][11:]
    b = b"".join(parts)
    vector(
        "dropped_bytes",
        "12 frames; bytes 8..10 of frame 6 dropped (19 bytes left). Frame 7 "
        "(3 bytes earlier) is anchored by frame 6's sync. One framing error, 19 skipped, one gap.",
        b,
        s.frames({6}, shift={7: -3}),
        stats(len(b), 11, framing_errors=1, bytes_skipped=19, gaps=1, missing_frames=1),
    )

    s = Stream(ticks(12))
    parts = list(s.parts)
    parts[6] = parts[6][:11] + bytes([0x00, 0xFF, 0xFF, 0x1F, 0xFF]) + parts[6][11:]
    b = b"".join(parts)
    vector(
        "inserted_bytes",
        "12 frames; 5 bytes (00 FF FF 1F FF, a false sync) inserted after "
        "byte 10 of frame 6. Frame 7 (5 bytes later) anchored by frame 6's sync. One framing "
        "error, 27 skipped, one gap.",
        b,
        s.frames({6}, shift={7: 5}),
        stats(len(b), 11, framing_errors=1, bytes_skipped=27, gaps=1, missing_frames=1),
    )

    s = Stream(ticks(12))
    parts = list(s.parts)
    parts[6] = parts[6][:21] + b"\x00"
    b = b"".join(parts)
    vector(
        "sync_destroyed",
        "12 frames; frame 6's sync FF FF became FF 00. Frame 6 rejected; "
        "frame 7 has no sync before it and is confirmed by frame 8 (look-ahead). One framing "
        "error, 22 skipped, one gap.",
        b,
        s.frames({6}),
        stats(len(b), 11, framing_errors=1, bytes_skipped=22, gaps=1, missing_frames=1),
    )

    s = Stream(ticks(12))
    parts = list(s.parts)
    parts[10] = parts[10][:21] + b"\x00"
    b = b"".join(parts)
    vector(
        "sync_destroyed_last",
        "12 frames; frame 10's sync destroyed. Frame 11 ends the "
        "stream: no sync before it and nothing after to confirm it, so it is not decoded "
        "(never guessed). One framing error; 44 bytes skipped, of which the 21 left after the "
        "last candidate position are truncated.",
        b,
        s.frames({10, 11}),
        stats(len(b), 10, framing_errors=1, bytes_skipped=44, bytes_truncated=21),
    )

    data = [fields(i) for i in range(12)]
    for d in data:
        d[8] = 0x1FFF
    s = Stream(ticks(12, start=0xFF00), data)
    parts = list(s.parts)
    f = bytearray(parts[6])
    f[10] = 0xE5
    parts[6] = bytes(f)
    b = b"".join(parts)
    vector(
        "resync_tick_ff",
        "12 frames, ticks 0xFF00 + 17 i and last field 0x1FFF (FF FF FF FF "
        "at each boundary); frame 6's roll-rate high byte set to 0xE5. A reader that takes the "
        "first FF FF after the damage would start one byte early; frame 7 is found at its true "
        "offset. One framing error, 22 skipped, one gap.",
        b,
        s.frames({6}),
        stats(len(b), 11, framing_errors=1, bytes_skipped=22, gaps=1, missing_frames=1),
    )

    # --- timing ------------------------------------------------------------------------------
    u = ticks(7) + [1000 + 17 * 6] + [1000 + 17 * 7] + [1000 + 17 * 10, 1000 + 17 * 11, 1000 + 17 * 12]
    s = Stream(u)
    b = b"".join(s.parts)
    vector(
        "duplicate_and_gap",
        "12 clean frames: frame 7 repeats frame 6's tick (a duplicate; dropped, time must "
        "increase, its 22 bytes skipped), and after frame 8 two samples are missing (step 51 = 3 x 17): one gap, two missing.",
        b,
        [f for i, f in enumerate(s.frames(set())) if i != 7],
        stats(len(b), 11, duplicate_ticks=1, gaps=1, missing_frames=2, bytes_skipped=22, frames_dropped=1),
    )

    for name, start in (("tick_damaged", 1000), ("tick_damaged_high", 40000)):
        s = Stream(ticks(12, start=start))
        parts = list(s.parts)
        bad_tick = (start + 17 * 6) ^ 0x8000
        parts[6] = struct.pack(">H", bad_tick) + parts[6][2:]
        b = b"".join(parts)
        expected = s.frames(set())
        # Frame 6 is decoded with its damaged tick, a forward step of ~32768 from frame 5 (a
        # suspect gap, so it is held); frame 7 sits 34 ticks (2 intervals) after frame 5, so
        # frame 6 was an outlier: its time, which does not fit between frames 5 and 7, is set
        # midway (start + 17 * 6) and time continues from frame 5; no gap remains.
        expected[6]["tick"] = bad_tick
        expected[6]["tick_unwrapped"] = start + 17 * 6
        vector(
            name,
            f"12 frames, ticks {start} + 17 i; bit 15 of frame 6's tick flipped (the "
            "format cannot see it). Frame 6 keeps its raw tick but its time is repaired midway "
            "between frames 5 and 7; frame 7 on are unshifted (without the outlier test they "
            "would be 128 s late). One tick outlier, no gap.",
            b,
            expected,
            stats(len(b), 12, tick_outliers=1),
        )

    u = [(512 * i) // 200 for i in range(31) if i != 20]
    s = Stream(u)
    b = b"".join(s.parts)
    vector(
        "rate200_gap",
        "A 200 Hz device (ticks floor(2.56 i), steps of 2 or 3) with sample 20 "
        "missing (step 5): one gap, one missing frame; the 2/3 steps are not gaps.",
        b,
        s.frames(set()),
        stats(len(b), 30, gaps=1, missing_frames=1),
    )


def main() -> None:
    build()
    write_vectors(HERE, VECTORS, FRAME_LEN)


if __name__ == "__main__":
    main()
