"""`kinetrack bench core`: the foundation's figures, measured side by side in one run.

- decoder throughput (MB/s): the Rust decoder, batch and streamed in 64 KiB chunks, beside a
  straightforward pure-Python `struct` decoder, on the same synthetic thesis stream;
- thesis-filter throughput (samples/s): the Rust filter, batch and chunked, beside the pure-Python
  port of process_data.m;
- memory of chunked processing: `kinetrack decode` + `kinetrack process` on synthetic recordings of
  growing length, each in its own process, peak RSS reported (flat = chunking works).

Records are flat `{"dataset","trial","method","metric","value","unit"}`. Nothing is asserted."""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from . import decoder, memory
from . import filter as filter_bench


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, help="write the records as JSON here")
    parser.add_argument(
        "--decoder-bytes",
        type=int,
        default=44_000_000,
        help="synthetic stream size for the decoder (default 44 MB = 2 M frames)",
    )
    parser.add_argument("--filter-samples", type=int, default=1_000_000)
    parser.add_argument(
        "--memory-hours",
        type=float,
        nargs="*",
        default=[1.0, 24.0, 168.0],
        help="recording lengths (hours of thesis-device data) for the memory run; "
        "none to skip (default 1 h, 1 day, 1 week)",
    )
    parser.add_argument(
        "--work-dir", type=Path, default=None, help="where the synthetic recordings go (default: a temporary folder)"
    )


def _median(records: list[dict], method: str) -> float:
    return statistics.median(r["value"] for r in records if r["method"] == method)


def run(args: argparse.Namespace) -> int:
    records: list[dict] = []

    print(f"decoder: {args.decoder_bytes / 1e6:.0f} MB synthetic thesis stream, 3 trials (median)")
    dec = decoder.measure(args.decoder_bytes, trials=3)
    records += dec
    py = _median(dec, "python_struct")
    for method in decoder.METHODS:
        v = _median(dec, method)
        print(f"  {method:<22} {v:10.1f} MB/s   {v / py:7.1f} x pure Python")

    print(f"thesis filter: {args.filter_samples:,} synthetic samples (best of 3)")
    flt = filter_bench.measure(args.filter_samples)
    records += flt
    port = next(r["value"] for r in flt if r["method"].endswith("python-port"))
    for r in flt:
        print(f"  {r['method']:<40} {r['value']:14,.0f} samples/s  {r['value'] / port:9.1f} x port")

    if args.memory_hours:
        print("chunked processing memory (kinetrack decode + process, one process each):")
        mem = memory.measure(args.memory_hours, work_dir=args.work_dir, progress=print)
        records += mem
        for r in mem:
            if r["metric"] == "peak_rss_mb":
                print(f"  {r['trial']:>10} {r['method']:<10} peak RSS {r['value']:8.1f} MB")
            elif r["metric"] == "wall_s":
                print(f"  {r['trial']:>10} {r['method']:<10} wall     {r['value']:8.1f} s")

    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(records, indent=1))
        print(f"wrote {args.out}")
    return 0
