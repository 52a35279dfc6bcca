"""`kinetrack emulate`: a simulated device on a pseudo-terminal, like the real one's UART.

Prints the pty path on stdout (again after each replug), streams until the scenario ends or
Ctrl-C. With --truth DIR it writes the scenario's ground truth, the emulator's settings and the
fault log (faults.json, offsets into the clean encoded stream) there."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from .options import non_negative_int, positive_float

DEFAULT_DEVICE = "thesis-nelson2005"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "emulate",
        help="emulate a device on a pseudo-terminal",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--scenario", required=True, help="simulator scenario (kinetrack.sim.SCENARIOS)")
    p.add_argument("--device", default=DEFAULT_DEVICE, help=f"device profile (default {DEFAULT_DEVICE})")
    p.add_argument("--seed", type=non_negative_int, default=0, help="simulator seed (default 0)")
    p.add_argument("--speed", type=positive_float, default=1.0, help="run N times faster than real time")
    p.add_argument(
        "--duration",
        type=positive_float,
        default=None,
        metavar="S",
        help="send only the packets of the first S seconds",
    )
    p.add_argument(
        "--faults", default=None, metavar="SPEC", help="e.g. drop=0.01,flip=0.01,overrun=512,disconnect=3+1.5,seed=7"
    )
    p.add_argument(
        "--truth", type=Path, default=None, metavar="DIR", help="write ground truth, emulator.json and faults.json here"
    )
    p.add_argument(
        "--link",
        type=Path,
        default=None,
        metavar="PATH",
        help="keep a symlink to the current pty here (stable across replugs)",
    )
    p.add_argument("--wait-reader", action="store_true", help="start streaming only once a reader has opened the port")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..io.outputs import output_dir
    from ..source.emulator import Emulator, simulate_emission, write_json_atomic
    from ..source.faults import parse_faults

    faults = parse_faults(args.faults)
    truth = args.truth
    if truth is not None:
        output_dir(truth)  # an existing file or an unwritable folder fails before the simulation
    emission, stream = simulate_emission(args.scenario, args.device, args.seed, args.duration)
    if truth is not None:
        stream.save_truth(truth / "truth.npz")  # + truth.json

    def opened(path: str) -> None:
        try:
            print(path, flush=True)
        except (BrokenPipeError, OSError):
            pass  # whoever launched us stopped listening; the device keeps streaming
        where = f" (link {args.link})" if args.link else ""
        print(f"kinetrack emulate: {args.scenario} on {path}{where}", file=sys.stderr, flush=True)

    def save_log(log) -> None:
        if truth is not None:
            write_json_atomic(
                truth / "faults.json", {"spec": faults.to_dict(), "counts": log.counts(), "events": log.events}
            )

    emu = Emulator(
        emission,
        speed=args.speed,
        faults=faults,
        seed=args.seed,
        link=args.link,
        wait_reader=args.wait_reader,
        on_open=opened,
        on_fault_log=save_log,
    )
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        log = emu.run(stop)
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    save_log(log)
    if truth is not None:
        write_json_atomic(
            truth / "emulator.json",
            {
                "scenario": args.scenario,
                "device": args.device,
                "seed": args.seed,
                "speed": args.speed,
                "duration_s": args.duration,
                "frames": int(len(emission.send_s)),
                "clean_bytes": len(emu.clean),
                "bytes_written": emu.bytes_written,
                "ptys": emu.paths,
                "interrupted": stop.is_set(),
            },
        )
    c = log.counts()
    print(
        f"kinetrack emulate: sent {emu.bytes_written} of {len(emu.clean)} bytes "
        f"({len(emission.send_s)} packets); faults {c}",
        file=sys.stderr,
    )
    return 0
