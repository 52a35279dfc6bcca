"""The thesis packet codec from Python: golden vectors (shared with the Rust tests, built by
construction), streaming = batch, resume from saved state, bad input, and hypothesis properties
of resynchronisation under random corruption."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinetrack import _core, wire
from kinetrack.bench import decoder as bench_decoder

VECTORS = Path(__file__).parent / "vectors" / "thesis"
NAMES = sorted(p.name[: -len(".hex")] for p in VECTORS.glob("*.hex"))


def read_hex(path: Path) -> bytes:
    text = "".join(line.split("#", 1)[0] for line in path.read_text().splitlines())
    return bytes.fromhex("".join(text.split()))


def expected(name: str) -> dict:
    return json.loads((VECTORS / f"{name}.expected.json").read_text())


def frames_as_records(f: wire.Frames) -> list[dict]:
    return [
        {
            "byte_offset": int(f.byte_offset[i]),
            "tick": int(f.tick[i]),
            "tick_unwrapped": int(f.tick_unwrapped[i]),
            "data": [int(v) for v in f.data[i]],
        }
        for i in range(len(f))
    ]


def test_vectors_are_present():
    assert len(NAMES) >= 15
    for name in [
        "clean",
        "tick_wrap",
        "ff_before_sync",
        "ff_after_sync",
        "truncated_end",
        "truncated_middle",
        "garbage_prefix",
        "bitflip_high",
        "dropped_bytes",
        "inserted_bytes",
    ]:
        assert name in NAMES


@pytest.mark.parametrize("name", NAMES)
def test_golden_vector(name):
    doc = expected(name)
    frames, stats = wire.decode(read_hex(VECTORS / f"{name}.hex"))
    assert frames_as_records(frames) == doc["frames"]
    assert stats.as_dict() == doc["stats"]
    np.testing.assert_array_equal(frames.time_s, frames.tick_unwrapped / 512.0)


@pytest.mark.parametrize("name", NAMES)
def test_golden_vector_one_byte_at_a_time(name):
    data = read_hex(VECTORS / f"{name}.hex")
    dec = wire.ThesisDecoder()
    parts = [dec.feed(data[i : i + 1]) for i in range(len(data))]
    parts.append(dec.finish())
    assert frames_as_records(wire.Frames.concat(parts)) == expected(name)["frames"]
    assert dec.stats().as_dict() == expected(name)["stats"]


def test_frames_dtypes_and_shapes():
    frames, _ = wire.decode(read_hex(VECTORS / "clean.hex"))
    assert frames.tick.dtype == np.int64 and frames.tick.shape == (8,)
    assert frames.tick_unwrapped.dtype == np.int64
    assert frames.time_s.dtype == np.float64
    assert frames.data.dtype == np.uint16 and frames.data.shape == (8, 9)
    assert frames.byte_offset.dtype == np.int64
    np.testing.assert_array_equal(frames.field("temp_yaw"), frames.data[:, 8])
    with pytest.raises(KeyError, match="unknown data field"):
        frames.field("gyro_x")
    empty, stats = wire.decode(b"")
    assert len(empty) == 0 and empty.data.shape == (0, 9) and stats.frames == 0


def test_encode_matches_struct_layout():
    rng = np.random.default_rng(3)
    ticks = rng.integers(0, 65536, 50)
    data = rng.integers(0, 0x2000, (50, 9))
    oracle = b"".join(struct.pack(">11H", t, *d, 0xFFFF) for t, d in zip(ticks, data))
    assert wire.encode(ticks, data) == oracle
    assert wire.encode(ticks.astype(np.uint16), data.astype(np.uint16)) == oracle
    assert wire.encode(list(ticks), data.tolist()) == oracle


def test_tick_unwrap_matches_numpy_oracle():
    rng = np.random.default_rng(4)
    # Irregular ≈ 30 Hz steps (14..20 ticks) over many wraps: no gaps by the 1.5 × typical rule.
    unwrapped = 60000 + np.cumsum(rng.integers(14, 21, 20000))
    ticks = unwrapped % 65536
    frames, stats = wire.decode(wire.encode(ticks, np.zeros((len(ticks), 9), int)))
    oracle = ticks[0] + np.concatenate([[0], np.cumsum(np.diff(ticks) % 65536)])
    np.testing.assert_array_equal(frames.tick_unwrapped, oracle)
    np.testing.assert_array_equal(frames.tick_unwrapped, unwrapped)
    assert stats.tick_wraps == int(unwrapped[-1] // 65536 - unwrapped[0] // 65536)
    assert stats.gaps == 0 and stats.duplicate_ticks == 0


@pytest.mark.parametrize(
    ("ticks", "data", "match"),
    [
        ([0], [[0] * 8 + [0x2000]], "temp_yaw"),
        ([0], [[-1] + [0] * 8], "0..8191"),
        ([70000], [[0] * 9], "16-bit"),
        ([-1], [[0] * 9], "16-bit"),
        ([0, 1], [[0] * 9], "samples"),
        ([0], [[0] * 8], r"\(N, 9\)"),
        ([0.5], [[0] * 9], "integers"),
        ([0], [[0.0] * 9], "integers"),
        ([[0]], [[0] * 9], "1-D"),
    ],
)
def test_encode_refuses_bad_input(ticks, data, match):
    with pytest.raises(_core.CoreError, match=match):
        wire.encode(np.asarray(ticks), np.asarray(data))


def test_decode_refuses_bad_input():
    with pytest.raises(_core.CoreError, match="not str"):
        wire.decode("00ff")  # type: ignore[arg-type]
    with pytest.raises(_core.CoreError, match="bytes-like"):
        wire.decode(12)  # type: ignore[arg-type]
    with pytest.raises(_core.CoreError, match="unknown ThesisDecoder parameter"):
        wire.ThesisDecoder(gap_ratio=2.0)
    with pytest.raises(_core.CoreError, match="gap_factor"):
        wire.ThesisDecoder(gap_factor=0.9)
    with pytest.raises(_core.CoreError, match="gap_factor"):
        wire.decode(b"", gap_factor=float("nan"))
    # bytearray and memoryview are accepted like bytes
    data = read_hex(VECTORS / "clean.hex")
    for form in (bytearray(data), memoryview(data)):
        assert len(wire.decode(form)[0]) == 8


def damaged_stream() -> bytes:
    ticks = (np.arange(300) * 17 + 65000) % 65536
    data = (np.arange(300 * 9).reshape(300, 9) * 37) % 0x2000
    b = bytearray(wire.encode(ticks, data))
    del b[22 * 250 + 5 : 22 * 250 + 9]
    b[22 * 150 + 21] = 0x00
    b[22 * 100 : 22 * 100] = b"\xff\xff\x00\xff\xff"
    b[22 * 50 + 2] = 0x40
    return bytes(b[:-9])


def test_resume_from_saved_state_equals_straight_run():
    b = damaged_stream()
    straight, straight_stats = wire.decode(b)
    assert straight_stats.framing_errors == 4 and straight_stats.bytes_truncated == 13
    for cut in (1, 22, 23, 1101, 2203, 3311, 5500, len(b) - 5):
        first = wire.ThesisDecoder()
        parts = [first.feed(b[:cut])]
        saved = json.loads(json.dumps(first.get_state()))
        second = wire.ThesisDecoder()
        second.set_state(saved)
        parts += [second.feed(b[cut:]), second.finish()]
        assert frames_as_records(wire.Frames.concat(parts)) == frames_as_records(straight)
        assert second.stats() == straight_stats


def test_inconsistent_state_is_refused():
    dec = wire.ThesisDecoder()
    dec.feed(read_hex(VECTORS / "clean.hex")[:30])
    state = dec.get_state()
    state["stats"]["bytes_in"] += 1
    with pytest.raises(_core.CoreError, match="do not add up"):
        wire.ThesisDecoder().set_state(state)
    with pytest.raises(_core.CoreError, match="does not fit"):
        wire.ThesisDecoder().set_state({"pending": []})


# ---- properties --------------------------------------------------------------------------


@st.composite
def clean_streams(draw):
    """Realistic ticks (sometimes near the wrap, so 0xFF high bytes and 0xFFFF occur) and data
    that is random or has low byte 0xFF next to the sync; numpy from a drawn seed keeps it fast."""
    n = draw(st.integers(20, 60))
    start = draw(st.one_of(st.integers(0, 65535), st.integers(0xFF00, 0xFFFF)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    ticks = (start + np.concatenate([[0], np.cumsum(rng.integers(1, 40, n - 1))])) % 65536
    data = rng.integers(0, 0x2000, (n, 9))
    special = rng.random((n, 9)) < draw(st.sampled_from([0.0, 0.1, 0.3]))
    data[special] = rng.choice([0x1FFF, 0x00FF], special.sum())
    return ticks, data


edits = st.lists(
    st.tuples(
        st.sampled_from(["insert", "delete", "replace"]),
        st.integers(0, 10**6),
        st.one_of(st.binary(min_size=1, max_size=30), st.integers(1, 8).map(lambda k: b"\xff" * k)),
    ),
    min_size=1,
    max_size=4,
)


def corrupt(clean: bytes, ops) -> tuple[bytes, list[int | None]]:
    """Corrupted bytes and, per byte, its clean position (None: inserted or replaced)."""
    s = [(b, i) for i, b in enumerate(clean)]
    for kind, pos, new in ops:
        n = len(s)
        if kind == "insert":
            p = pos % (n + 1)
            s[p:p] = [(b, None) for b in new]
        elif kind == "delete":
            p = pos % max(n, 1)
            del s[p : p + len(new)]
        else:
            p = pos % max(n, 1)
            for k, b in enumerate(new[: max(0, n - p)]):
                s[p + k] = (b, None)
    return bytes(b for b, _ in s), [o for _, o in s]


def corrupted_marks(origin: list[int | None]) -> np.ndarray:
    bad = np.array([o is None for o in origin], dtype=bool)
    if origin and origin[0] not in (None, 0):
        bad[0] = True
    for i in range(1, len(origin)):
        a, b = origin[i - 1], origin[i]
        if a is not None and b is not None and b != a + 1:
            bad[i - 1] = bad[i] = True
    return bad


@settings(max_examples=150, deadline=None)
@given(clean_streams(), edits)
def test_corruption_never_invents_a_frame_and_recovers_within_two_frames(stream, ops):
    ticks, data = stream
    clean = wire.encode(ticks, data)
    b, origin = corrupt(clean, ops)
    bad = corrupted_marks(origin)
    frames, stats = wire.decode(b)
    assert stats.bytes_in == 22 * stats.frames + stats.bytes_skipped

    for i in range(len(frames)):
        q = int(frames.byte_offset[i])
        assert b[q : q + 22] == struct.pack(">H9HH", frames.tick[i], *frames.data[i], 0xFFFF)
        if not bad[q : q + 22].any():
            assert origin[q] % 22 == 0, f"misaligned frame at {q} from clean bytes"

    last_bad = int(np.flatnonzero(bad)[-1]) if bad.any() else None
    decoded = {int(o): i for i, o in enumerate(frames.byte_offset)}
    for q in range(len(b) - 21):
        o = origin[q]
        if o is None or o % 22 or bad[q : q + 22].any():
            continue
        if last_bad is not None and q <= last_bad + 44:
            continue
        assert q in decoded, f"clean frame {o // 22} at {q} lost (last corruption {last_bad})"
        i = decoded[q]
        assert int(frames.tick[i]) == int(ticks[o // 22])
        np.testing.assert_array_equal(frames.data[i], data[o // 22])


@settings(max_examples=100, deadline=None)
@given(clean_streams(), edits, st.lists(st.integers(1, 120), min_size=1, max_size=10))
def test_any_chunking_equals_batch(stream, ops, sizes):
    b, _ = corrupt(wire.encode(*stream), ops)
    dec = wire.ThesisDecoder()
    parts, i, k = [], 0, 0
    while i < len(b):
        s = sizes[k % len(sizes)]
        parts.append(dec.feed(b[i : i + s]))
        i, k = i + s, k + 1
    parts.append(dec.finish())
    batch, batch_stats = wire.decode(b)
    assert frames_as_records(wire.Frames.concat(parts)) == frames_as_records(batch)
    assert dec.stats() == batch_stats


def reference_decode(b: bytes) -> tuple[list[int], dict[str, int]]:
    """Test oracle: the documented rule (docs/wire-thesis.md) restated over the whole buffer,
    with no streaming, locking or chunk bridging. Returns frame offsets and framing counters."""
    n = len(b)
    padded = b"\xff\xff" + b  # the start of the stream counts as a sync

    def well_formed(p: int) -> bool:
        return (
            p + 22 <= n and b[p + 20] == 0xFF and b[p + 21] == 0xFF and all(b[p + 2 + 2 * k] <= 0x1F for k in range(9))
        )

    offsets, runs, p, skipping = [], 0, 0, False
    while p + 22 <= n:
        sync_before = padded[p] == 0xFF and padded[p + 1] == 0xFF
        if well_formed(p) and (sync_before or well_formed(p + 22)):
            offsets.append(p)
            p += 22
            skipping = False
        else:
            runs += not skipping
            skipping = True
            p += 1
    counters = {
        "framing_errors": runs,
        "bytes_skipped": n - 22 * len(offsets),
        "bytes_truncated": n - p,
    }
    return offsets, counters


@settings(max_examples=150, deadline=None)
@given(clean_streams(), edits)
def test_decoder_follows_the_documented_rule(stream, ops):
    b, _ = corrupt(wire.encode(*stream), ops)
    offsets, counters = reference_decode(b)
    frames, stats = wire.decode(b)
    assert_framed(offsets, frames.byte_offset.tolist(), stats.frames_dropped)
    got = {k: getattr(stats, k) for k in counters}
    got["bytes_skipped"] -= 22 * stats.frames_dropped  # framed, dropped for its time
    assert got == counters
    assert np.all(np.diff(frames.tick_unwrapped) > 0), "time strictly increases whatever the damage"


def assert_framed(reference: list[int], got: list[int], dropped: int) -> None:
    """The frames put out are the framed ones less exactly `dropped` (dropped for an impossible
    time, never for framing)."""
    assert len(reference) == len(got) + dropped
    it = iter(reference)
    assert all(any(r == g for r in it) for g in got), "a frame the rule did not frame"


@pytest.mark.parametrize("name", NAMES)
def test_golden_vectors_follow_the_documented_rule(name):
    offsets, counters = reference_decode(read_hex(VECTORS / f"{name}.hex"))
    doc = expected(name)
    assert_framed(offsets, [f["byte_offset"] for f in doc["frames"]], doc["stats"]["frames_dropped"])
    want = {k: doc["stats"][k] for k in counters}
    want["bytes_skipped"] -= 22 * doc["stats"]["frames_dropped"]
    assert counters == want


# ---- benchmark helper (no timing assertions) ---------------------------------------------


def test_python_comparison_decoder_agrees_on_a_clean_stream():
    b = bench_decoder.synthetic_stream(22 * 500)
    frames, _ = wire.decode(b)
    py = bench_decoder.python_struct_decode(b)
    assert [t[0] for t in py] == frames.tick.tolist()
    assert [list(t[1:]) for t in py] == frames.data.tolist()


def test_measure_records():
    records = bench_decoder.measure(22 * 2000, trials=1)
    assert {r["method"] for r in records} == {"rust_batch", "rust_stream_64k", "python_struct"}
    for r in records:
        assert r["dataset"] == "synthetic" and r["metric"] == "throughput_mb_s"
        assert r["unit"] == "MB/s" and r["trial"] == 0 and r["value"] > 0
