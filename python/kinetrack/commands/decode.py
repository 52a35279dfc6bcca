"""`kinetrack decode DIR`: rebuild a recording's sample table from its raw bytes alone.

Reads raw.bin in chunks with the profile embedded in meta.json and writes samples.parquet
(or OUT) atomically, so a failure never destroys the table that was there; OUT may not be one of
the recording's own files. Reports the decoder's counters and whether raw.bin still matches the
recording's manifest."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("decode", help="rebuild samples.parquet from raw.bin", description=__doc__)
    p.add_argument("recording", type=Path, metavar="DIR", help="recording directory")
    p.add_argument(
        "-o",
        "--out",
        type=Path,
        default=None,
        metavar="OUT",
        help="output parquet file or directory (default DIR/samples.parquet)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..io.recording import decode_recording

    summary = decode_recording(args.recording, args.out)
    qc = summary["qc"]
    check = summary.get("manifest") or {}
    manifest = {"verified": "raw.bin matches its manifest", "absent": "no manifest (not finalised)"}.get(
        check.get("status"),
        "raw.bin DIFFERS from its manifest: "
        + "; ".join(f"{k} {v}" for k, v in (check.get("files") or {}).items() if v != "ok"),
    )
    print(
        f"kinetrack decode: wrote {summary['file']}: {summary['rows']} rows from "
        f"{summary['raw_bytes']} bytes (framing errors {qc.get('framing_errors', 0)}, "
        f"bytes skipped {qc.get('bytes_skipped', 0)}, gaps {qc.get('gaps', 0)}, "
        f"tick outliers {qc.get('tick_outliers', 0)}, frames dropped {qc.get('frames_dropped', 0)}); {manifest}",
        file=sys.stderr,
    )
    return 0
