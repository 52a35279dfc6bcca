"""Throughput of the thesis-packet decoder: the Rust core (batch, and streaming in 64 KiB chunks)
against a straightforward pure-Python decoder, on the same synthetic stream.

``python_struct_decode`` is a COMPARISON ONLY: the decoder a user would write with ``struct``
(scan for a window that ends in FF FF and has 13-bit fields, unpack it, step 22 bytes). It has no
look-ahead, no tick unwrapping and no loss accounting, and kinetrack never uses it; the one
decoder is ``kinetrack.wire`` (Rust). ``measure`` returns flat records; ``kinetrack bench core``
collects them. Nothing here asserts timings.
"""

from __future__ import annotations

import argparse
import json
import struct
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .. import wire

CHUNK_BYTES = 64 * 1024
_PACKET = struct.Struct(">11H")


def synthetic_stream(n_bytes: int, seed: int = 0) -> bytes:
    """A clean stream of about ``n_bytes`` (whole packets): ≈ 30 Hz ticks with jitter, random
    13-bit data."""
    n = max(1, n_bytes // wire.FRAME_LEN)
    rng = np.random.default_rng(seed)
    ticks = (np.cumsum(rng.integers(14, 21, n)) % 65536).astype(np.int64)
    data = rng.integers(0, wire.DATA_MAX + 1, (n, 9), dtype=np.int64)
    return wire.encode(ticks, data)


def python_struct_decode(buf: bytes) -> list[tuple[int, ...]]:
    """Comparison only (see module doc): frames as (tick, nine fields) tuples."""
    out = []
    i, n = 0, len(buf)
    unpack = _PACKET.unpack_from
    while i + 22 <= n:
        v = unpack(buf, i)
        if v[10] == 0xFFFF and max(v[1:10]) <= 0x1FFF:
            out.append(v[:10])
            i += 22
        else:
            i += 1
    return out


def _rust_batch(buf: bytes) -> int:
    frames, _ = wire.decode(buf)
    return len(frames)


def _rust_stream(buf: bytes) -> int:
    dec = wire.ThesisDecoder()
    n = 0
    view = memoryview(buf)
    for i in range(0, len(buf), CHUNK_BYTES):
        n += len(dec.feed(view[i : i + CHUNK_BYTES]))
    return n + len(dec.finish())


def _python(buf: bytes) -> int:
    return len(python_struct_decode(buf))


METHODS: dict[str, Callable[[bytes], int]] = {
    "rust_batch": _rust_batch,
    "rust_stream_64k": _rust_stream,
    "python_struct": _python,
}


def measure(n_bytes: int = 4_000_000, trials: int = 3) -> list[dict[str, Any]]:
    """One record per method and trial: throughput in MB/s (10^6 bytes/s, wall clock) on the
    same synthetic stream of about ``n_bytes``. Every method must decode every frame."""
    buf = synthetic_stream(n_bytes)
    expected = len(buf) // wire.FRAME_LEN
    records = []
    for trial in range(trials):
        for method, fn in METHODS.items():
            t0 = time.perf_counter()
            n_frames = fn(buf)
            dt = time.perf_counter() - t0
            if n_frames != expected:
                raise RuntimeError(f"{method} decoded {n_frames} of {expected} frames")
            records.append(
                {
                    "dataset": "synthetic",
                    "trial": trial,
                    "method": method,
                    "metric": "throughput_mb_s",
                    "value": len(buf) / dt / 1e6,
                    "unit": "MB/s",
                }
            )
    return records


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--bytes", type=int, default=4_000_000, help="stream size (default 4 MB)")
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--out", help="write the records as JSON here")


def run(args: argparse.Namespace) -> int:
    records = measure(args.bytes, args.trials)
    for method in METHODS:
        values = sorted(r["value"] for r in records if r["method"] == method)
        print(f"{method:16s} median {values[len(values) // 2]:10.1f} MB/s over {len(values)} trials")
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(records, fh, indent=1)
    return 0
