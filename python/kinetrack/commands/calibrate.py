"""`kinetrack calibrate startup|six-position|temperature RECORDING -o PROFILE.json`: run a
calibration procedure on a recording and write the resulting device profile.

RECORDING is a directory written by `kinetrack record`, or an `.npz` file with `time_s` (N,)
and `data` (N, 9) counts. The raw counts are calibrated with --profile (default: the profile
embedded in the recording, else thesis-nelson2005); the procedure's correction is folded into
that profile and the result is written to -o, ready for `record`/`process --profile`.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

PROCEDURES = ("startup", "six-position", "temperature")


@dataclass
class RecordingArrays:
    time_s: np.ndarray
    counts: np.ndarray  # (N, 9)
    profile: object  # kinetrack.calibrate.Profile


def recording_arrays(path: str | Path, profile: str | None = None) -> RecordingArrays:
    """Time, raw counts and the profile to calibrate them with, from a recording or an .npz."""
    from ..calibrate import load_profile
    from ..errors import FormatError

    path = Path(path)
    embedded = None
    if path.is_dir():
        from ..io.recording import profile_from_meta, read_recording

        rec = read_recording(path)
        time_s, counts = rec.column("time_s"), rec.raw
        if profile is None and isinstance(rec.meta.get("profile"), dict):
            embedded = profile_from_meta(rec.meta)
    elif path.suffix == ".npz" and path.is_file():
        import zipfile

        try:
            with np.load(path, allow_pickle=False) as z:
                missing = {"time_s", "data"} - set(z.files)
                if missing:
                    raise FormatError(
                        f"{path} lacks {', '.join(sorted(missing))}: expected time_s (N,) and data (N, 9)"
                    )
                time_s, counts = z["time_s"], z["data"]
        except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
            if isinstance(exc, FormatError):
                raise
            raise FormatError(f"{path} is not a readable .npz file ({' '.join(str(exc).split())})") from None
        time_s, counts = np.asarray(time_s), np.asarray(counts)
        if time_s.ndim != 1 or counts.ndim != 2 or counts.shape != (len(time_s), 9):
            raise FormatError(f"{path}: time_s must be (N,) and data (N, 9); got {time_s.shape} and {counts.shape}")
    elif not path.exists():
        raise FileNotFoundError(f"recording {path} does not exist")
    else:
        raise FormatError(f"{path} is neither a recording directory nor an .npz file")
    prof = load_profile(profile) if profile is not None else (embedded or load_profile("thesis-nelson2005"))
    return RecordingArrays(np.asarray(time_s, dtype=np.float64), np.asarray(counts), prof)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate",
        help="fit a device profile from a recording",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    procs = p.add_subparsers(dest="procedure", metavar="PROCEDURE", required=True)
    helps = {
        "startup": "gyro bias (and 'down') from the first seconds at rest",
        "six-position": "accelerometer offset/scale/misalignment from ≥ 6 static orientations",
        "temperature": "gyro bias as a function of temperature from a long rest while warming",
    }
    for name in PROCEDURES:
        q = procs.add_parser(name, help=helps[name], description=helps[name])
        q.add_argument("recording", metavar="RECORDING", help="recording directory or .npz (time_s, data)")
        q.add_argument("-o", "--output", required=True, metavar="PROFILE.json", help="profile file to write")
        q.add_argument(
            "--profile",
            default=None,
            help="device profile the counts are calibrated with "
            "(name or path; default: the recording's embedded profile)",
        )
        q.add_argument("--name", default=None, help="name of the written profile (default: <profile>-<procedure>)")
        if name == "startup":
            q.add_argument("--window-s", type=float, default=None, help="start-up window length in s (default 5)")
            q.add_argument("--no-strict", action="store_true", help="warn instead of failing when not at rest")
        elif name == "six-position":
            q.add_argument(
                "--model",
                choices=("auto", "diagonal", "full"),
                default="auto",
                help="diagonal = offset + scale (≥ 6 poses); full adds misalignment (≥ 9 poses)",
            )
            q.add_argument("--min-duration-s", type=float, default=None, help="shortest pose kept, s (default 2)")
        else:
            q.add_argument("--degree", type=int, choices=(0, 1, 2), default=1, help="polynomial degree (default 1)")
        q.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import warnings

    from ..calibrate import six_position_calibration, startup_calibration, temperature_calibration
    from ..io.outputs import output_file

    output_file(args.output, inputs=[args.recording])
    arrays = recording_arrays(args.recording, args.profile)
    base = arrays.profile
    cal = base.apply(arrays.counts)
    name = args.name or f"{base.name}-{args.procedure}"
    if args.procedure == "startup":
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            r = startup_calibration(
                arrays.time_s, cal.acc_m_s2, cal.gyr_rad_s, args.window_s, strict=not args.no_strict
            )
        for w in caught:
            print(f"kinetrack calibrate: warning: {w.message}")
        out = r.apply_to(base).with_updates(name=name)
        summary = {
            "gyr_bias_rad_s": r.gyr_bias_rad_s.round(6).tolist(),
            "down": r.down.round(4).tolist(),
            "at_rest": r.at_rest,
            "samples": r.n,
        }
    elif args.procedure == "six-position":
        out = six_position_calibration(
            base,
            time_s=arrays.time_s,
            acc_m_s2=cal.acc_m_s2,
            gyr_rad_s=cal.gyr_rad_s,
            model=args.model,
            min_duration_s=args.min_duration_s,
            name=name,
        )
        h = out.history[-1]
        summary = {k: h[k] for k in ("model", "n_poses", "condition", "initial_rms_m_s2", "residual_rms_m_s2")}
    else:
        out = temperature_calibration(
            base, arrays.time_s, cal.acc_m_s2, cal.gyr_rad_s, cal.temp_c, degree=args.degree, name=name
        )
        h = out.history[-1]
        summary = {k: h[k] for k in ("degree", "n", "slope_rad_s_per_c", "initial_rms_rad_s", "residual_rms_rad_s")}
    path = out.save(args.output)
    print(f"{args.procedure}: {json.dumps(summary)}")
    print(path)
    return 0
