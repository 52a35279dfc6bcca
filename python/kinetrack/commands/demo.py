"""`kinetrack demo -o DIR`: the whole chain on an emulated device. Starts the emulator on a
pseudo-terminal, records it with the recorder (both as subprocesses, exactly as a user would run
them), processes the recording, draws the thesis figures (for the scenario's key moment: the
fall, when there is one) with the HTML summary, then writes the activity report of the
recording (`kinetrack report`: daily tables, data dictionary, `report/report.html`), a
comparison with the simulator's truth, and the patient report of several simulated clock
days (`patient-report/report.html` (+ report.pdf with Chromium): a baseline, a decline on the
last day, nights — what a physician would read); the summary links both reports; prints each
file.

The default scenario is a simulated patient's day (`patient-day`: night, sitting, standing,
walks, a fall and a lie on the floor) compressed 100× (24 h in 14.4 min) so that the thesis
device, emulated at 8× real time, streams it in under two minutes. The compressed day has no
whole clock day, hence the simulated patient days (`--patient-days`, 25 Hz, ≈ 1 min)."""

from __future__ import annotations

import argparse
import json
import os
import selectors
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from ..estimate.methods import (
    DEFAULT_STREAM_ORIENTATION,
    DEFAULT_THESIS_VARIANT,
    STREAM_ORIENTATIONS,
    THESIS_VARIANTS,
)

DEFAULT_SCENARIO = "patient-day"
# The thesis device sends ≈ 660 B/s and the emulated link carries 11,520 B/s, so up to ≈ 17×
# stays below the baud limit; 8× leaves margin on a loaded 2-core machine.
DEFAULT_SPEED = 8.0
# Thesis figures of a long scenario: this many seconds before and after its key moment.
MOMENT_BEFORE_S, MOMENT_AFTER_S = 25.0, 35.0
PORT_TIMEOUT_S = 30.0
MARKER = ".kinetrack-demo"
# The patient report: this many simulated clock days (the last one declining) at this rate —
# enough for a baseline, a change against it and nights, in about a minute.
PATIENT_DAYS = 5
PATIENT_RATE_HZ = 25.0
PATIENT_REPORT_DIR = "patient-report"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="emulate → record → process → figures → HTML summary", description=__doc__)
    p.add_argument("-o", "--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, help=f"simulated scenario (default {DEFAULT_SCENARIO})")
    p.add_argument("--speed", type=float, default=DEFAULT_SPEED, help=f"emulator speed-up (default {DEFAULT_SPEED:g}×)")
    p.add_argument("--variant", choices=THESIS_VARIANTS, default=DEFAULT_THESIS_VARIANT, help="thesis filter variant")
    p.add_argument(
        "--orientation",
        choices=STREAM_ORIENTATIONS,
        default=DEFAULT_STREAM_ORIENTATION,
        help="orientation filter: the thesis filter (default) or kinetrack's causal filter; "
        "position always comes from the thesis filter",
    )
    p.add_argument(
        "--patient-days",
        type=int,
        default=PATIENT_DAYS,
        metavar="N",
        help=f"simulated clock days in the patient report (default {PATIENT_DAYS}; 0 skips it; at least 2)",
    )
    p.set_defaults(func=run)


def _kinetrack(*args: str) -> list[str]:
    return [sys.executable, "-m", "kinetrack", *args]


def _read_port(proc: subprocess.Popen, timeout_s: float, log: Path) -> str:
    """The emulator's first stdout line is its pty path."""
    from ..errors import DeviceError

    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout_s
    line = b""
    while not line.endswith(b"\n"):
        left = deadline - time.monotonic()
        if left <= 0 or not sel.select(left):
            raise DeviceError(f"the emulator printed no port within {timeout_s:.0f} s")
        chunk = os.read(proc.stdout.fileno(), 1)
        if not chunk:
            raise DeviceError(f"the emulator exited before printing its port: {_tail(proc, log)}")
        line += chunk
    return line.decode().strip()


def _tail(proc: subprocess.Popen, log: Path) -> str:
    """The last line a subprocess wrote to its log (its error message), or its exit code."""
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        return "(still running)"
    # The recorder's status line is rewritten with carriage returns; take the last real line.
    text = log.read_text(errors="replace") if log.exists() else ""
    lines = [ln.strip() for ln in text.replace("\r", "\n").splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit code {proc.returncode}"


def _stop(proc: subprocess.Popen, grace_s: float) -> None:
    """SIGTERM to the child's process group (the recorder finalises on it), then SIGKILL."""
    from .children import stop

    stop(proc, grace_s)


def _patient_report(out_dir: Path, n_days: int) -> list[Path]:
    """The patient report of `n_days` simulated clock days (`present.report.demo`); its files,
    report.html first."""
    from ..present.report.demo import simulated_days_report
    from ..present.report.render import ASSETS_DIR

    rep = simulated_days_report(out_dir, n_days=n_days, rate_hz=PATIENT_RATE_HZ, pdf=True, edf=False)
    files = [rep["html"]] + ([rep["pdf"]] if rep["pdf"] else [])
    files += [out_dir / f for f in rep["files"]]
    return files + sorted((out_dir / ASSETS_DIR).iterdir())


def _foreign(path: Path, out: Path) -> None:
    """Refuse an -o whose recording/truth folders this command did not make (before any work)."""
    if path.exists() and not (out / MARKER).exists():
        from ..errors import KinetrackError

        raise KinetrackError(f"{path} exists and was not written by `kinetrack demo`; choose another -o")


def _drop_legacy(out: Path) -> None:
    """A demo folder from before outputs.json: its files are not in any commit's set, so they
    are removed here, just before the new set is committed (only in a folder this command made)."""
    from ..io.atomic import read_outputs_manifest

    if not (out / MARKER).exists():
        return
    listed = read_outputs_manifest(out)["files"]
    for name in ("truth", "recording", "report", PATIENT_REPORT_DIR):
        if (out / name).is_dir() and not any(k.startswith(name + "/") for k in listed):
            shutil.rmtree(out / name)


def _key_moment(rec_dir: Path, truth_dir: Path) -> tuple[tuple[float, float] | None, str | None]:
    """The recording-time window of the scenario's fall (from the emulator's truth, matched to
    the recorded frames by tick), or None for a short scenario drawn whole."""
    import numpy as np

    from ..estimate.recording_arrays import open_recording
    from ..present.truth import load_truth, match_by_tick
    from ..sim import load_truth as load_saved

    falls = [e for e in load_saved(truth_dir / "truth.npz").events if e.get("type") in ("fall", "fall_start")]
    if not falls:
        return None, None
    t_fall = float(falls[0]["time_s"])
    rec = open_recording(rec_dir)
    time_s = rec.samples.column("time_s").to_numpy()
    truth = load_truth(truth_dir)
    idx = match_by_tick(truth, rec.samples.column("tick").to_numpy(), time_s)
    true_t = np.where(idx >= 0, truth.time_s[np.maximum(idx, 0)], np.nan)
    sel = (true_t >= t_fall - MOMENT_BEFORE_S) & (true_t <= t_fall + MOMENT_AFTER_S)
    if sel.sum() < 10:
        return None, None
    return (
        float(time_s[sel].min()),
        float(time_s[sel].max()),
    ), f"the fall at {t_fall:.0f} s of the scenario: {MOMENT_BEFORE_S:.0f} s before to {MOMENT_AFTER_S:.0f} s after"


def truth_comparison(truth_dir: Path, rep: dict) -> dict:
    """What the activity report measured next to the simulator's truth of the same scenario:
    time per posture (from the truth's per-packet labels), steps (true heel strikes), falls."""
    import numpy as np

    from ..sim import load_truth as load_saved

    saved = load_saved(truth_dir / "truth.npz")
    labels = np.asarray(saved.truth["labels"]).astype(str)
    t = np.asarray(saved.time_s, np.float64)
    dt = np.diff(t, append=t[-1] + np.median(np.diff(t)))
    dur_min = lambda *names: float(dt[np.isin(labels, names)].sum() / 60.0)  # noqa: E731
    days = rep["days"]
    total = lambda k: float(sum(d.get(k, 0.0) or 0.0 for d in days))  # noqa: E731
    ev = saved.events
    return {
        "scenario": saved.meta.get("scenario"),
        "truth": {
            "lying_min": dur_min("lying"),
            "sitting_min": dur_min("sitting"),
            "standing_min": dur_min("standing"),
            "walking_min": dur_min("walking"),
            "steps": sum(1 for e in ev if e.get("type") == "step"),
            "sit_to_stand": sum(1 for e in ev if e.get("type") == "sit_to_stand"),
            "falls": sum(1 for e in ev if e.get("type") in ("fall", "fall_start")),
        },
        "measured": {
            "lying_min": 60.0 * total("lying_h"),
            "sitting_min": 60.0 * total("sitting_h"),
            "standing_min": 60.0 * total("standing_h"),
            "walking_min": total("walking_min"),
            "steps": int(total("steps")),
            "sit_to_stand": int(total("sit_to_stand")),
            "fall_events": sum(1 for e in rep["events"] if e.get("kind") == "fall"),
            "alerts": [a["rule"] for a in rep["alerts"]],
        },
    }


def run(args: argparse.Namespace) -> int:
    from ..errors import KinetrackError
    from ..present.sources import simulate_stream

    if not args.speed > 0:
        raise KinetrackError(f"--speed must be positive, got {args.speed}")
    if args.patient_days < 0 or args.patient_days == 1:
        raise KinetrackError(f"--patient-days must be 0 (skip) or at least 2, got {args.patient_days}")
    # Validate the scenario (and learn its length) before starting any process.
    stream = simulate_stream(args.scenario)
    duration_s = float(stream.time_s[-1] - stream.time_s[0])
    from ..io.lock import folder_lock
    from ..io.outputs import output_dir

    # Absolute before anything changes the working directory (the demo runs inside its staging
    # folder): a relative -o such as the README's `demo-out` must still name the same folder.
    out = output_dir(Path(args.out)).resolve()
    # One demo per folder, held until this function returns: a second one at once would clear
    # and interleave this one's recording.
    demo_lock = folder_lock(out, what="demo folder")
    demo_lock.__enter__()
    for p in (out / "truth", out / "recording", out / PATIENT_REPORT_DIR):
        _foreign(p, out)
    # Everything is made in a staging folder inside `out` and committed as one unit at the end
    # (io/atomic.Commit, unit "demo": journalled renames, outputs.json listing every file with
    # its sha256): a killed or failed demo leaves the previous demo whole, never a mix of two.
    from ..io.atomic import Commit

    commit = Commit(out, unit="demo").__enter__()
    cwd = os.getcwd()
    try:
        stage = commit.staging_dir()
        # Made from inside the staging folder with relative paths, so every path written into
        # the outputs ("recording", "truth") is still right once they are renamed into `out`.
        os.chdir(stage)
        try:
            staged = _demo(args, out.resolve(), Path("."), duration_s)
        finally:
            os.chdir(cwd)
        (stage / MARKER).write_text("written by kinetrack demo\n")
        _drop_legacy(out)
        commit.adopt_tree(stage)
    except BaseException as exc:
        commit.__exit__(type(exc), exc, exc.__traceback__)
        raise
    commit.__exit__(None, None, None)
    seen: set[Path] = set()
    for p in staged:
        final = out / p
        if final not in seen:
            seen.add(final)
            print(final)
    return 0


def _demo(args: argparse.Namespace, out: Path, stage: Path, duration_s: float) -> list[Path]:
    """The demo's outputs, written under `stage` (the working directory, "."); returns their
    paths relative to it."""
    from ..analyse.report import report_recording
    from ..errors import DeviceError
    from ..present.report import present_recording

    truth_dir, rec_dir, patient_dir = stage / "truth", stage / "recording", stage / PATIENT_REPORT_DIR

    wall_s = duration_s / args.speed
    # The recorder opens the emulator's symlink, not the pty itself: the emulator removes the
    # link when it closes, so a recorder that retries cannot reopen a /dev/pts/N that the
    # system has meanwhile handed to another program.
    link = out / "port"
    # Their messages and the recorder's status line go to log files: a pipe nobody drains
    # would fill up and block them.
    logs = {"emulate": stage / "emulate.log", "record": stage / "record.log"}
    emu_log = open(logs["emulate"], "wb")
    rec_log = open(logs["record"], "wb")
    from .children import popen, terminate_on_sigterm

    terminate_on_sigterm()  # a plain kill stops the children through the finally below
    emu = popen(
        _kinetrack(
            "emulate",
            "--scenario",
            args.scenario,
            "--speed",
            f"{args.speed:g}",
            "--truth",
            str(truth_dir),
            "--wait-reader",
            "--link",
            str(link),
        ),
        stdout=subprocess.PIPE,
        stderr=emu_log,
    )
    rec = None
    try:
        _read_port(emu, PORT_TIMEOUT_S, logs["emulate"])
        rec = popen(
            _kinetrack("record", "--port", str(link), "-o", str(rec_dir), "--duration", f"{wall_s + 5.0:.3f}"),
            stdout=rec_log,
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + wall_s * 3 + 30.0
        while emu.poll() is None:
            if rec.poll() is not None:  # the recorder gave up early: say why, do not wait
                raise DeviceError(f"the recorder stopped before the emulator finished: {_tail(rec, logs['record'])}")
            if time.monotonic() > deadline:
                raise DeviceError(f"the emulator did not finish {duration_s:.1f} s of {args.scenario} in time")
            time.sleep(0.1)
        if emu.returncode != 0:
            raise DeviceError(f"the emulator failed: {_tail(emu, logs['emulate'])}")
        # Let the recorder drain what the pty still holds, then ask it to finalise.
        try:
            rec.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            _stop(rec, grace_s=20.0)
        if rec.returncode not in (0, -signal.SIGTERM, 128 + signal.SIGTERM, 130):
            raise DeviceError(f"the recorder failed: {_tail(rec, logs['record'])}")
    finally:
        for proc in (rec, emu):
            if proc is not None:
                _stop(proc, grace_s=5.0)
        emu_log.close()
        rec_log.close()
    if not (rec_dir / "meta.json").exists():
        raise DeviceError(f"the recorder wrote no recording in {rec_dir}")

    written = [logs["emulate"], logs["record"]]
    window, moment = _key_moment(rec_dir, truth_dir)
    written += sorted(p for p in rec_dir.iterdir() if p.is_file() and not p.name.startswith("."))
    written += sorted(p for p in truth_dir.rglob("*") if p.is_file())
    written += present_recording(
        rec_dir,
        stage,
        truth=truth_dir,
        variant=args.variant,
        orientation=args.orientation,
        title=f"kinetrack demo: {args.scenario}",
        label=f"emulated {args.scenario}, recorded",
        details={
            "scenario": args.scenario,
            "emulator speed-up": f"{args.speed:g}×",
            **({"figures": moment} if moment else {}),
        },
        window_s=window,
        links={
            "activity report of this recording": "report/report.html",
            **(
                {f"patient report ({args.patient_days} simulated days)": f"{PATIENT_REPORT_DIR}/report.html"}
                if args.patient_days
                else {}
            ),
        },
    )
    rep = report_recording(rec_dir, stage / "report", title=f"kinetrack demo: {args.scenario}, activity report")
    written += [stage / "report" / f for f in rep["files"]]
    comparison = stage / "truth_comparison.json"
    comparison.write_text(json.dumps(truth_comparison(truth_dir, rep), indent=1) + "\n")
    written.append(comparison)
    if args.patient_days:
        written += _patient_report(patient_dir, args.patient_days)
    return written
