"""The `kinetrack` command. Each subcommand lives in `kinetrack.commands.<name>` and exposes
`add_parser(subparsers)`, which registers its parser and sets `func(args) -> int`."""

from __future__ import annotations

import argparse
import importlib
import sys

# Order shown in --help; one module each under kinetrack/commands/.
COMMANDS = [
    "emulate",
    "record",
    "decode",
    "calibrate",
    "process",
    "plot",
    "report",
    "export",
    "demo",
    "bench",
    "serve",
    "admin",
    "demo_serve",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="kinetrack",
        description="Wearable inertial sensing for patient monitoring: emulate a device, record it, "
        "decode, calibrate, estimate orientation and position, plot and report.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"kinetrack {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"kinetrack.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"kinetrack.commands.{name}":
                raise
            continue
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from .errors import user_errors

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("kinetrack: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader (e.g. `| head`) went away: not an error of ours; silence the flush at exit.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except user_errors() as exc:
        print(f"kinetrack {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
