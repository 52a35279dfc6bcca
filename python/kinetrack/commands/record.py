"""`kinetrack record`: record a device (or the emulator) into a recording directory.

Raw bytes are written first (raw.bin), decoded live, calibrated with the profile into
samples.parquet; unplug/replug is survived and logged; Ctrl-C or SIGTERM finalises cleanly."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from ..estimate.methods import PLACEMENTS as PLACEMENTS_REGISTRY

PLACEMENTS = tuple(PLACEMENTS_REGISTRY)  # estimate.methods


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="record a device into a recording directory", description=__doc__)
    p.add_argument(
        "--port",
        required=True,
        help="device path (/dev/ttyUSB0, a pty, a symlink) or pyserial URL (socket://host:port)",
    )
    p.add_argument(
        "-o",
        "--out",
        required=True,
        type=Path,
        metavar="DIR",
        help="new recording directory (must not exist or be empty)",
    )
    p.add_argument("--profile", default="thesis-nelson2005", help="device profile name or JSON path")
    p.add_argument("--placement", choices=PLACEMENTS, default=None, help="where the sensor is worn")
    p.add_argument("--subject", default=None, metavar="ID", help="subject identifier")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds (host time)")
    p.add_argument(
        "--lsl",
        default=None,
        metavar="NAME",
        help="also stream raw and calibrated channels as Lab Streaming Layer outlets NAME-raw / NAME-calibrated",
    )
    p.add_argument(
        "--lsl-wait",
        type=float,
        default=0.0,
        metavar="S",
        help="with --lsl: wait up to S seconds for an LSL inlet (e.g. LabRecorder) before recording starts",
    )
    from ..source.uploader import add_upload_args

    add_upload_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..calibrate import load_profile
    from ..errors import KinetrackError
    from ..source.recorder import link_health, record

    if args.duration is not None and not args.duration > 0:
        raise KinetrackError(f"--duration must be > 0 s, got {args.duration}")
    profile = load_profile(args.profile)  # an unknown profile fails before anything is created
    on_chunk = None
    if getattr(args, "lsl", None):
        from ..export.lsl import recorder_hook

        on_chunk = recorder_hook(profile, args.lsl, args.subject, wait_for_inlet_s=args.lsl_wait)
    from ..source.uploader import start_from_args

    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    uploader = start_from_args(args)  # gateway: uploads raw.bin as the recorder writes it
    try:
        meta = record(
            args.port,
            args.out,
            profile,
            placement=args.placement,
            subject=args.subject,
            duration_s=args.duration,
            stop=stop,
            on_chunk=on_chunk,
        )
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        if uploader is not None:
            uploader.stop(drain_s=args.upload_drain)
    qc = meta["qc"]
    print(
        f"kinetrack record: wrote {args.out}: raw.bin {meta['raw_bytes']} bytes, "
        f"samples.parquet {meta['samples']['rows']} rows, events.jsonl, meta.json "
        f"({link_health(qc)}, disconnects {qc.get('disconnects', 0)})",
        file=sys.stderr,
    )
    return 0
