"""Progress of long work (`process`, `report`, `batch`, `bench week`): a tqdm bar with ETA when
stderr is a terminal, otherwise plain log lines through `logging` (at most one every
`LOG_EVERY_S`, with the fraction done and an ETA), nothing with `quiet`.

Commands take `--quiet` / `--verbose` (`add_log_options`) and call `configure_logging` once."""

from __future__ import annotations

import argparse
import logging
import sys
import time

log = logging.getLogger("kinetrack.progress")
LOG_EVERY_S = 10.0


def add_log_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress bar or progress log lines")
    p.add_argument("--verbose", action="store_true", help="debug log lines")


class _StderrHandler(logging.StreamHandler):
    """Writes to the sys.stderr of the moment (a command run in-process under a redirect)."""

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr
        super().emit(record)


def configure_logging(quiet: bool = False, verbose: bool = False) -> None:
    """kinetrack's log lines to stderr: warnings only with `quiet`, debug with `verbose`, else
    info. Configures the "kinetrack" logger once (a library user's own logging is left alone
    until a command runs)."""
    level = logging.WARNING if quiet else (logging.DEBUG if verbose else logging.INFO)
    logger = logging.getLogger("kinetrack")
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        logger.addHandler(handler)
        logger.propagate = False
    logger.setLevel(level)


class Progress:
    """`update(n)` as work is done (in `unit`s of `total`; `total` None: unknown), `close()` at
    the end (or use it as a context manager). `note` shows what is being worked on."""

    def __init__(self, total: float | None, desc: str, unit: str = "it", quiet: bool = False, scale: float = 1.0):
        self.total, self.desc, self.unit, self.quiet, self.scale = total, desc, unit, quiet, scale
        self.done = 0.0
        self.t0 = self._last = time.monotonic()
        self.bar = None
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(
                total=None if total is None else (total if scale == 1.0 else total * scale),
                desc=desc,
                unit=unit,
                unit_scale=scale != 1.0 or None,
                file=sys.stderr,
                dynamic_ncols=True,
            )

    def update(self, n: float = 1, note: str | None = None, force_log: bool = False) -> None:
        self.done += n
        if self.quiet:
            return
        if self.bar is not None:
            if note:
                self.bar.set_postfix_str(note[:40], refresh=False)
            self.bar.update(n if self.scale == 1.0 else n * self.scale)
            return
        now = time.monotonic()
        if not force_log and now - self._last < LOG_EVERY_S:
            return
        self._last = now
        log.info("%s", self.line(now, note))

    def line(self, now: float | None = None, note: str | None = None) -> str:
        el = (now or time.monotonic()) - self.t0
        done = f"{self.done * self.scale:.6g} {self.unit}"
        if self.total:
            frac = min(self.done / self.total, 1.0)
            eta = el / frac * (1.0 - frac) if frac > 0 else float("nan")
            done = f"{100 * frac:.0f} % ({done} of {self.total * self.scale:.6g}); ETA {eta:.0f} s"
        return f"{self.desc}: {done}, {el:.0f} s" + (f"; {note}" if note else "")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        elif not self.quiet and time.monotonic() - self.t0 >= LOG_EVERY_S:
            log.info("%s: done in %.0f s", self.desc, time.monotonic() - self.t0)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
