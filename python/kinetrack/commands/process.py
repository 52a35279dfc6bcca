"""`kinetrack process DIR`: estimate orientation, bias, rest and position for a recording and
write `tracks.parquet` and `qc.json` into it."""

from __future__ import annotations

import argparse

from ..estimate.methods import (
    DEFAULT_STREAM_ORIENTATION,
    DEFAULT_THESIS_VARIANT,
    STREAM_ORIENTATIONS,
    THESIS_VARIANTS,
)
from ..progress import add_log_options


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("process", help="estimate tracks for a recording", description=__doc__)
    p.add_argument("recording", metavar="DIR", help="recording directory written by `kinetrack record`")
    p.add_argument(
        "--variant",
        choices=THESIS_VARIANTS,
        default=DEFAULT_THESIS_VARIANT,
        help=f"thesis filter variant (default: {DEFAULT_THESIS_VARIANT}; 'published' keeps the MATLAB's faults)",
    )
    p.add_argument(
        "--orientation",
        choices=STREAM_ORIENTATIONS,
        default=DEFAULT_STREAM_ORIENTATION,
        help="orientation filter: the thesis filter (default) or kinetrack's causal filter; "
        "position always comes from the thesis filter",
    )
    p.add_argument(
        "--profile", default=None, help="re-calibrate the raw counts with this device profile (name or path)"
    )
    p.add_argument(
        "--truth",
        default=None,
        metavar="DIR",
        help="ground truth from `kinetrack emulate --truth DIR`: adds the inclination error to the QC",
    )
    p.add_argument(
        "--navigation",
        action="store_true",
        help="also run drift-compensated position by placement (ZUPT for a foot, step-and-heading "
        "for the trunk) and add it to the QC; it runs segment by segment (cut at rest, ≤ 10 min "
        "each unless no rest is met), so memory stays flat however long the recording is",
    )
    add_log_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..estimate.qc import QC_FILE
    from ..estimate.recording_arrays import open_recording_checks
    from ..estimate.tracks import TRACKS_FILE
    from ..io.recording_chunks import expected_rows
    from ..present.truth import load_truth
    from ..progress import Progress, configure_logging

    rec = Path(args.recording)
    truth = load_truth(args.truth) if args.truth is not None else None  # a bad path fails first
    configure_logging(args.quiet, args.verbose)
    open_recording_checks(rec)
    bar = Progress(expected_rows(rec), "process", "samples", quiet=args.quiet)
    try:
        _process(args, rec, truth, bar.update)
    finally:
        bar.close()
    print(rec / TRACKS_FILE)
    print(rec / QC_FILE)
    return 0


def _process(args: argparse.Namespace, rec, truth, progress) -> None:
    from ..errors import KinetrackError
    from ..estimate.pipeline import process_recording
    from ..estimate.recording_arrays import open_recording, recording_arrays
    from ..present.truth import aligned_truth_quat, error_stats_deg, inclination_error_rad

    if truth is None:
        # Streams the recording chunk by chunk through a session (navigation segment by
        # segment): memory stays flat however long it is.
        process_recording(
            rec,
            variant=args.variant,
            profile=args.profile,
            orientation=args.orientation,
            collect=False,
            navigation=args.navigation,
            progress=progress,
        )
    else:
        arrays = recording_arrays(open_recording(rec), args.profile)
        ref = aligned_truth_quat(truth, arrays.tick, arrays.time_s, arrays.raw)

        def truth_qc(tracks) -> dict:
            if len(tracks) != len(ref):
                raise KinetrackError(
                    f"{rec}: {len(arrays.time_s) - len(tracks)} samples with damaged times were dropped; "
                    "they cannot be matched to the truth"
                )
            return {"inclination_error": error_stats_deg(inclination_error_rad(tracks.quat, ref))}

        process_recording(
            rec,
            variant=args.variant,
            profile=args.profile,
            orientation=args.orientation,
            arrays=arrays,
            qc_extra=truth_qc,
            progress=progress,
        )
