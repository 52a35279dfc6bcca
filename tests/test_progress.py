"""Progress of long commands: log lines (fraction done, ETA) when stderr is not a terminal, a tqdm
bar when it is, nothing with --quiet."""

from __future__ import annotations

import io
import logging
import sys

from kinetrack import progress


def test_log_lines_say_fraction_and_eta(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    monkeypatch.setattr(progress, "LOG_EVERY_S", 0.0)
    progress.configure_logging()
    with progress.Progress(200, "process", "samples") as bar:
        bar.update(50)
        bar.update(50, note="chunk 2")
    lines = err.getvalue().splitlines()
    assert lines[0].startswith("INFO kinetrack.progress: process: 25 % (50 samples of 200); ETA")
    assert lines[1].startswith("INFO kinetrack.progress: process: 50 % (100 samples of 200)")
    assert lines[1].endswith("; chunk 2")


def test_quiet_says_nothing_and_a_terminal_gets_a_bar(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    monkeypatch.setattr(progress, "LOG_EVERY_S", 0.0)
    progress.configure_logging(quiet=True)
    with progress.Progress(10, "report", quiet=True) as bar:
        bar.update(5)
    assert err.getvalue() == ""
    logging.getLogger("kinetrack.progress").info("hidden")  # --quiet: warnings only
    assert err.getvalue() == ""

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty = Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    with progress.Progress(10, "batch", "rec") as bar:
        bar.update(4)
    assert "batch:" in tty.getvalue() and "4/10" in tty.getvalue()
