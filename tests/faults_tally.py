"""The fault-injection suite's tally (tests/test_faults_*.py): every injected fault is counted by
category and outcome into one JSON file, `out/faults-tally.json` (or $KINETRACK_FAULTS_TALLY),
from which docs/reliability.md's table is made. The file is rewritten from scratch by the first
record of each pytest process, so it always describes one run of the suite.

Outcomes: `clear_error` (exit 2, one line, no traceback), `damage_reported` (success, and the QC
or summary names the damage), `handled` (success or a consistent state with nothing to report:
a kill that left the previous or the new outputs whole), `traceback`, `hang`, `silent_wrong`
(success, output differs from the undamaged truth, nothing reported), `data_lost` (bytes that
were on disk before the command are gone or changed).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
from pathlib import Path

OUTCOMES = ("clear_error", "damage_reported", "handled", "traceback", "hang", "silent_wrong", "data_lost")
ROOT = Path(__file__).resolve().parents[1]
_fresh = {"done": False}


def tally_path() -> Path:
    return Path(os.environ.get("KINETRACK_FAULTS_TALLY", ROOT / "out" / "faults-tally.json"))


def record(category: str, outcome: str, note: str = "") -> None:
    assert outcome in OUTCOMES, outcome
    path = tally_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {} if not _fresh["done"] or not path.exists() else json.loads(path.read_text())
    _fresh["done"] = True
    row = doc.setdefault(category, {"tried": 0, **{o: 0 for o in OUTCOMES}, "examples": []})
    row["tried"] += 1
    row[outcome] += 1
    if note and outcome not in ("clear_error", "damage_reported", "handled") or len(row["examples"]) < 2 and note:
        row["examples"].append(f"{outcome}: {note}"[:200])
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, path)


def one_line_error(rc: int, err: str) -> bool:
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    return rc == 2 and len(lines) == 1 and "Traceback" not in err and "error:" in lines[0]


def invoke(*argv: str) -> tuple[int | None, str, BaseException | None]:
    """`kinetrack ARGV` in this process: (exit code, stderr, escaped exception)."""
    from kinetrack.cli import main

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            rc = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse
            rc = int(exc.code or 0)
        except BaseException as exc:  # a traceback for the user
            return None, err.getvalue(), exc
    return rc, err.getvalue(), None


def kinetrack_cmd(*argv: str) -> list[str]:
    return [sys.executable, "-m", "kinetrack", *map(str, argv)]


def run_sub(*argv: str, timeout_s: float = 120.0, preexec=None, **kw) -> tuple[int | None, str]:
    """`kinetrack ARGV` as a subprocess: (exit code or None on a hang, stderr)."""
    try:
        p = subprocess.run(
            kinetrack_cmd(*argv), capture_output=True, text=True, timeout=timeout_s, preexec_fn=preexec, **kw
        )
    except subprocess.TimeoutExpired:
        return None, "hang"
    return p.returncode, p.stderr


def classify_error(rc, err, exc=None) -> str:
    """For a case that must fail: clear_error, traceback or hang."""
    if exc is not None or "Traceback" in (err or ""):
        return "traceback"
    if rc is None:
        return "hang"
    return "clear_error" if one_line_error(rc, err) else "traceback"


def markdown_table(doc: dict) -> str:
    """The tally as the table in docs/reliability.md (`python tests/faults_tally.py`)."""
    cols = ("tried", *OUTCOMES)
    head = "| category | " + " | ".join(c.replace("_", " ") for c in cols) + " |"
    lines = [head, "|" + "---|" * (len(cols) + 1)]
    total = dict.fromkeys(cols, 0)
    for name in sorted(doc):
        row = doc[name]
        lines.append(f"| {name} | " + " | ".join(str(row[c]) for c in cols) + " |")
        for c in cols:
            total[c] += row[c]
    lines.append("| **total** | " + " | ".join(f"**{total[c]}**" for c in cols) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown_table(json.loads(tally_path().read_text())))
