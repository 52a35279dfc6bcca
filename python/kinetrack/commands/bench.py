"""`kinetrack bench NAME`: benchmarks, each in `kinetrack.bench.<NAME>` with
`add_arguments(parser)` and `run(args) -> int`. Benchmarks print and write figures; they
never assert timings (tests do not time anything)."""

from __future__ import annotations

import argparse
import importlib

# name -> one-line help; a module missing from this build is reported, not hidden.
BENCHMARKS = {
    "core": "decoder and thesis-filter throughput against pure-Python versions; memory in chunks",
    "orientation": "orientation filters and peers on BROAD-format trials",
    "decoder": "decoder throughput only (see core)",
    "position": "foot ZUPT and trunk step-and-heading against gaitmap and double integration on reference trials",
    "falls": "fall detection on SisFall-layout folders (sensitivity, false alarms per hour, specificity)",
    "activity": "activity and transition recognition on HAPT-format CSV",
    "gait": "initial contacts, steps and cadence on lower-back reference trials beside mobgap",
    "week": "a simulated 7-day recording through the whole pipeline: wall time and peak memory",
    "read": "device-file read throughput beside actfast, pygt3x and scikit-digital-health; a synthetic AX6 week read+processed+reported",
    "sleep": "sleep periods (bedtime / wake) and the rest-activity rhythm beside skdh and pyActigraphy on simulated nights",
    "webapp": "web app in headless Chromium: live view frames/s and sample-to-screen latency, list load, page memory",
    "serve": "one-node service: sustained 100-Hz devices, chunk→analysed p50/p99, fall→socket, 24-h backlog × real time",
    "serve_scale": "scale-out on NATS JetStream + PostgreSQL: devices per worker, p99, takeover; FHIR export size/time",
}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run a benchmark", description=__doc__)
    bsub = p.add_subparsers(dest="benchmark", metavar="NAME", required=True)
    for name, help_text in BENCHMARKS.items():
        bp = bsub.add_parser(name, help=help_text, description=help_text)
        try:
            module = importlib.import_module(f"kinetrack.bench.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"kinetrack.bench.{name}":
                raise
            bp.set_defaults(func=_missing(name))
            continue
        except Exception as exc:  # one broken benchmark must not take the whole CLI down
            bp.set_defaults(func=_broken(name, exc))
            continue
        module.add_arguments(bp)
        bp.set_defaults(func=module.run)


def _missing(name: str):
    def run(_args: argparse.Namespace) -> int:
        from ..errors import KinetrackError

        raise KinetrackError(f"benchmark {name!r} is not part of this build")

    return run


def _broken(name: str, exc: Exception):
    def run(_args: argparse.Namespace) -> int:
        raise RuntimeError(f"benchmark {name!r} failed to import: {exc!r}") from exc

    return run
