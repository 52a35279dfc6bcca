"""The `kinetrack` command. Each subcommand lives in `kinetrack.commands.<name>` and exposes
`add_parser(subparsers)`, which registers its parser and sets `func(args) -> int`."""

from __future__ import annotations

import argparse
import errno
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
    "batch",
    "export",
    "demo",
    "bench",
    "serve",
    "admin",
    "demo_serve",
]


class OneLineParser(argparse.ArgumentParser):
    """A usage error is one line naming the command and the problem (exit 2), not the usage
    block; `--help` still shows the usage."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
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
    from .heap import keep_large_blocks_on_heap

    keep_large_blocks_on_heap()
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
        print(f"kinetrack {args.command}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:
        if exc.errno not in OS_ADVICE:
            raise
        print(f"kinetrack {args.command}: error: {os_error_message(exc)}", file=sys.stderr)
        return 2


# Errors of the machine, not of kinetrack: errno -> what to do. Anything else is a bug and keeps
# its traceback.
OS_ADVICE = {
    errno.ENOSPC: "the disk is full; free space and run again",
    errno.EFBIG: "the file size limit was reached; raise the limit (ulimit -f) or write elsewhere",
    errno.EDQUOT: "the disk quota is exhausted; free space and run again",
    errno.EACCES: "permission denied; check the file's and its folder's permissions",
    errno.EPERM: "operation not permitted; check the file's and its folder's permissions",
    errno.EROFS: "the file system is read-only; write elsewhere",
    errno.EIO: "an input/output error from the device; check the disk or port",
    errno.ENOTDIR: "a path component is not a directory",
    errno.EISDIR: "it is a directory; give a file",
    errno.EEXIST: "it already exists",
    errno.ENAMETOOLONG: "the file name is too long",
    errno.EMFILE: "too many open files; raise the limit (ulimit -n)",
}


def os_error_message(exc: OSError) -> str:
    where = exc.filename if exc.filename is not None else "a file"
    return f"{where}: {OS_ADVICE[exc.errno]} ({exc.strerror or exc})"


def one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
