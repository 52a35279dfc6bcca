"""`kinetrack batch DATADIR -o OUT [--settings FILE.toml]`: every recording under DATADIR
(Axivity, ActiGraph, GENEActiv, Matrix, ActiLife CSV, CSV/Parquet with a column map, kinetrack
recordings) through the pipeline with one settings file; in parallel on the local cores, or on
a Dask cluster with `--scheduler ADDRESS`; recordings already done with the same settings and
content are skipped; study tables in OUT/study/, one report per person in OUT/recordings/."""

from __future__ import annotations

import argparse

from ..progress import add_log_options
from .options import positive_int


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("batch", help="analyse every recording of a study folder", description=__doc__)
    p.add_argument("data_dir", help="folder with the recordings (searched recursively)")
    p.add_argument("-o", "--out", required=True, help="output folder")
    p.add_argument("--settings", help="TOML settings file (see docs/batch.md); default settings if omitted")
    p.add_argument("--workers", type=positive_int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask distributed scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--tz", help="patients' IANA zone (overrides [session] tz)")
    add_log_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..batch import load_settings, parse_settings, run_batch, summary_table
    from ..progress import configure_logging

    configure_logging(args.quiet, args.verbose)
    settings = load_settings(args.settings)
    if args.tz:
        d = settings.to_dict()
        d["session"]["tz"] = args.tz
        settings = parse_settings(d)
    res = run_batch(args.data_dir, args.out, settings, workers=args.workers, scheduler=args.scheduler, quiet=args.quiet)
    print(summary_table(res["rows"]))
    print(f"study outputs in {args.out}/study (wall time {res['wall_s']:.1f} s)")
    return 1 if any(r["status"] == "error" for r in res["rows"]) else 0
