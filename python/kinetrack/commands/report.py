"""`kinetrack report RECORDING -o DIR`: daily and per-person tables (CSV + Parquet) with a
data dictionary, walking bouts, transitions, events and alerts, and the patient report
(report.html + report_files/: headline against baseline, hourly heat maps, sleep, a
timeline per local day; report.pdf with --pdf). `--simulate-patient DAYS` reports a simulated patient instead (ground truth
in `truth.csv`), at modern-IMU or, with `--as-thesis-device`, thesis-device fidelity."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..progress import add_log_options
from .options import fraction, non_negative_int, positive_int


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="activity, posture and gait report of a recording", description=__doc__)
    p.add_argument("recording", nargs="?", help="recording directory")
    p.add_argument("-o", "--out", required=True, help="output directory")
    p.add_argument("--upright-axis", default="0,0,1", help="sensor axis pointing up when standing (x,y,z)")
    p.add_argument(
        "--simulate-patient", type=positive_int, metavar="DAYS", help="report a simulated patient of DAYS days"
    )
    p.add_argument("--seed", type=non_negative_int, default=0)
    p.add_argument("--fall-day", type=non_negative_int, default=None, help="(simulated) day with a fall, 0 .. DAYS-1")
    p.add_argument("--day-fraction", type=fraction, default=1.0, help="(simulated) compress each day, in (0, 1]")
    p.add_argument("--as-thesis-device", action="store_true", help="(simulated) thesis hardware")
    p.add_argument("--no-falls", action="store_true", help="skip fall detection")
    p.add_argument("--tz", default=None, help="patient's time zone (IANA name; default: the recording's, else UTC)")
    p.add_argument("--pdf", action="store_true", help="also print report.pdf (headless Chromium, when installed)")
    add_log_options(p)
    p.set_defaults(func=run)


def _axis(text: str) -> list[float]:
    from ..errors import KinetrackError

    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 3 or not any(v):
        raise KinetrackError(f"--upright-axis must be three numbers x,y,z, not all zero; got {text!r}")
    return v


def simulated(days: int, seed: int, fall_day, day_fraction: float, thesis: bool):
    from ..sim import thesis_device
    from ..sim.patient import plan_days, render_day

    plans = plan_days(days, seed=seed, fall_day=fall_day, day_fraction=day_fraction)
    parts = [render_day(p, seed=seed) for p in plans]
    t = np.concatenate([d.time_s for d in parts])
    a = np.concatenate([d.acc_m_s2 for d in parts])
    g = np.concatenate([d.gyr_rad_s for d in parts])
    if thesis:
        t, a, g, _ = thesis_device.reduce(t, a, g, seed=seed)
    truth = [p.truth() for p in plans]
    return t, a, g, truth


def run(args: argparse.Namespace) -> int:
    from ..errors import KinetrackError
    from ..io.lock import folder_lock
    from ..io.outputs import output_dir

    up = _axis(args.upright_axis)
    if args.recording and args.simulate_patient:
        raise KinetrackError("give a RECORDING or --simulate-patient DAYS, not both")
    sim_only = [o for o, v in (("--fall-day", args.fall_day), ("--as-thesis-device", args.as_thesis_device)) if v]
    if args.recording and sim_only:
        raise KinetrackError(f"{', '.join(sim_only)} only apply to --simulate-patient")
    if args.simulate_patient and args.fall_day is not None and args.fall_day >= args.simulate_patient:
        raise KinetrackError(
            f"--fall-day {args.fall_day} is outside the {args.simulate_patient} simulated day(s) "
            f"(0 .. {args.simulate_patient - 1})"
        )
    out = output_dir(Path(args.out), inputs=[args.recording])
    lock = folder_lock(out, what="report folder")  # one report into a folder at a time
    lock.__enter__()  # held until this process's run returns
    # Everything is written into a staging folder and committed as one unit (io/atomic.py): a
    # crash or a full disk leaves the previous report whole, never a mix of two.
    from ..io.atomic import Commit

    commit = Commit(out, unit="report").__enter__()
    try:
        rep = _write(args, commit.staging_dir(), up, commit)
    except BaseException as exc:
        commit.__exit__(type(exc), exc, exc.__traceback__)
        raise
    commit.__exit__(None, None, None)
    print(
        f"{len(rep['days'])} day(s), {sum(d['steps'] for d in rep['days'])} steps, "
        f"{len(rep['alerts'])} alert(s) → {out}/report.html"
    )
    for a in rep["alerts"]:
        print(f"  {a['severity']:<7} {a['rule']:<15} t={a['time_s']:.0f} s  {a['message']}")
    return 0


def _write(args: argparse.Namespace, out: Path, up: list[float], commit) -> dict:
    """The report into `out` (a staging folder), adopted by `commit`."""
    from ..analyse.report import build_report, clip_fractions
    from ..errors import KinetrackError

    if args.simulate_patient:
        t, a, g, truth = simulated(
            args.simulate_patient, args.seed, args.fall_day, args.day_fraction, args.as_thesis_device
        )
        qc = {"source": "simulated patient" + (" (thesis device)" if args.as_thesis_device else " (modern IMU)")}
        acc_range = None
        if args.as_thesis_device:
            from ..sim import thesis_device

            acc_range = thesis_device.ACC_RANGE_M_S2
            qc.update(clip_fractions(a, g, thesis_device.ACC_RANGE_M_S2, thesis_device.GYR_RANGE_RAD_S))
        out.mkdir(parents=True, exist_ok=True)
        import pyarrow as pa
        import pyarrow.csv as pcsv

        pcsv.write_csv(pa.Table.from_pylist(truth), out / "truth.csv")
        rep = build_report(
            out,
            t,
            a,
            g,
            None,
            "kinetrack report: simulated patient",
            up,
            qc,
            with_falls=not args.no_falls,
            acc_range_m_s2=acc_range,
            pdf=args.pdf,
        )
    else:
        if not args.recording:
            raise KinetrackError("give a RECORDING directory or --simulate-patient DAYS")
        from ..analyse.report import report_recording
        from ..io.recording_chunks import expected_rows
        from ..progress import Progress, configure_logging

        configure_logging(args.quiet, args.verbose)
        with Progress(expected_rows(args.recording), "report", "samples", quiet=args.quiet) as bar:
            rep = report_recording(
                args.recording, out, up, with_falls=not args.no_falls, tz=args.tz, pdf=args.pdf, progress=bar.update
            )
    commit.adopt_tree(out)
    return rep
