"""`kinetrack plot (RECORDING | --scenario NAME) --figure 6-1|6-2|6-3|error|all -o DIR`: the thesis
figures (and the orientation error against truth) as PNGs; prints each path."""

from __future__ import annotations

import argparse

from ..estimate.methods import (
    DEFAULT_STREAM_ORIENTATION,
    DEFAULT_THESIS_VARIANT,
    STREAM_ORIENTATIONS,
    THESIS_VARIANTS,
)
from .options import non_negative_int


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="draw the thesis figures from a recording or a simulation", description=__doc__)
    p.add_argument("recording", nargs="?", metavar="RECORDING", help="recording directory")
    p.add_argument("--scenario", help="simulate this scenario instead of reading a recording")
    p.add_argument("--device", default="thesis-nelson2005", help="device profile for --scenario")
    p.add_argument("--seed", type=non_negative_int, default=0, help="simulation seed for --scenario")
    p.add_argument("--truth", metavar="DIR", help="ground truth for a recording (from `kinetrack emulate --truth`)")
    p.add_argument("--figure", default="all", help="6-1, 6-2, 6-3, error or all (default)")
    p.add_argument("--variant", choices=THESIS_VARIANTS, default=DEFAULT_THESIS_VARIANT, help="thesis filter variant")
    p.add_argument(
        "--orientation",
        choices=STREAM_ORIENTATIONS,
        default=DEFAULT_STREAM_ORIENTATION,
        help="orientation filter: the thesis filter (default) or kinetrack's causal filter; "
        "position always comes from the thesis filter",
    )
    p.add_argument("--profile", default=None, help="re-calibrate a recording's raw counts with this profile")
    p.add_argument("-o", "--out", required=True, metavar="DIR", help="output directory for the PNGs")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..errors import KinetrackError
    from ..io.outputs import output_dir
    from ..present import figures, sources

    if (args.recording is None) == (args.scenario is None):
        raise KinetrackError("give either a RECORDING directory or --scenario NAME")
    output_dir(args.out, inputs=[args.recording, args.truth])
    # Reject a bad figure name before the (slower) simulation or processing.
    figures.figure_names(args.figure, has_truth=True)
    if args.scenario is not None:
        src = sources.from_scenario(
            args.scenario, device=args.device, seed=args.seed, variant=args.variant, orientation=args.orientation
        )
    else:
        src = sources.from_recording(
            args.recording, variant=args.variant, profile=args.profile, truth=args.truth, orientation=args.orientation
        )
        _warn_damage(args.recording)
    for plotted in figures.make_figures(src, args.figure, args.out):
        print(plotted.path)
    return 0


# Decoder counters (kinetrack.wire.DecoderStats) that only move when bytes are damaged.
DAMAGE_COUNTERS = ("framing_errors", "bytes_skipped", "tick_outliers", "frames_dropped", "duplicate_ticks")


def _warn_damage(recording: str) -> None:
    """A plot has no QC file: damage the bytes show (a truncated raw.bin, a manifest that no
    longer matches) is said on stderr, one line each, and the figures are drawn from what is left."""
    import sys
    from pathlib import Path

    from ..io.recording_chunks import recording_qc

    if not (Path(recording) / "raw.bin").is_file():
        return
    qc = recording_qc(recording)
    if "truncated" in qc:
        print(f"warning: {qc['truncated']['message']}; plotted what is left", file=sys.stderr)
    elif qc["integrity"].get("status") == "damaged":
        bad = "; ".join(f"{k}: {v}" for k, v in qc["integrity"]["files"].items() if v != "ok")
        print(f"warning: {recording}: differs from its manifest ({bad})", file=sys.stderr)
    seen = {k: qc["decoder"].get(k, 0) for k in DAMAGE_COUNTERS if qc["decoder"].get(k, 0)}
    if seen:
        said = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in seen.items())
        print(f"warning: {recording}: damaged bytes in raw.bin ({said}); plotted what decodes", file=sys.stderr)
