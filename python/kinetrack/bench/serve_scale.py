"""`kinetrack bench serve_scale --database postgresql://… --nats nats://…`: the scale-out figures
of the service on NATS JetStream + PostgreSQL, as JSON records (`metric`, `value`, `unit`, …).
Everything listens on 127.0.0.1; every phase is bounded (steps, seconds, timeouts).

Devices send the one-node benchmark's 100-Hz imu28 stream (bench/serve.py), one 1-s chunk per
second, through the service's `Ingest` (in this process, no HTTP) → JetStream → worker
processes (`python -m kinetrack.serve.roles worker`, one analysis thread each, pinned to a core
each when there are two). Before any measured window every device's first `LIVE_WARMUP_S`
chunks are sent as a backlog and analysed, so the window times live analysis, not the
session's 30-s start-up (which holds samples, then analyses them at once).

* Ramp (`--workers`, `--devices`, `--step-s`): for 1 and 2 workers, steps of devices; per step
  chunks offered / analysed, ingest acknowledgement latency (submit → on disk, in PostgreSQL
  and stored by JetStream) and worker latency (stored by JetStream → analysed, alerts stored),
  p50/p99. A step is *sustained* when ≥ 99 % of its chunks were analysed within 3 s of its end
  and the p99 ≤ `--p99-ms`; `devices` is the largest sustained step, `two_worker_ratio` 2 / 1.
* Live comparison (`--live-devices`, `--live-s`): the same fixed load through 1 worker, then
  2; chunks analysed, latency, and CPU ms per chunk of the workers and of this process (load
  generator + ingest) — which of the two is the bottleneck on this machine.
* Drain (`--drain-devices`, `--drain-s`): a backlog analysed by the one-node pool (in-process,
  the service's own alert path) and by 1 and 2 workers fed by JetStream: chunks per wall
  second and per CPU-second of the analysing processes (`worker_vs_one_node`,
  `two_vs_one_worker`).
* Takeover: with two workers under load, SIGKILL the one owning the most patients and time
  until every one of its patients is analysed again by the survivor.
* FHIR: export of `--fhir-patient-days` patient-days (a full daily row, `--fhir-bouts` walking
  bouts and one alert per day) — wall time and bytes.

Every process shares this machine's cores with the database, NATS and the load generator; the
records say so (`cores`).

The rig and load are in `serve_scale_load`, the measured phases in `serve_scale_phases` and
`serve_scale_fhir`; this module holds the arguments and the run."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from ..serve.live import LIVE_EMIT_EVERY_S
from .serve_scale_fhir import fhir_export
from .serve_scale_load import (
    LIVE_WARMUP_S,
    device_chunks,
    record,
)
from .serve_scale_phases import drain, live_compare, measure

__all__ = ["add_arguments", "run"]

log = logging.getLogger("kinetrack.bench.serve_scale")


def add_arguments(p) -> None:
    p.add_argument(
        "--database", default=None, help="postgresql://… (a fresh database is created per run; not with --fhir-only)"
    )
    p.add_argument("--nats", default=None, help="nats://host:port with JetStream (not with --fhir-only)")
    p.add_argument("--workers", default="1,2", help="worker counts to measure (default 1,2)")
    p.add_argument("--devices", default="10,20,40,60,80", help="device ramp (default 10,20,40,60,80)")
    p.add_argument("--step-s", type=float, default=15.0, help="seconds of load per step")
    p.add_argument("--p99-ms", type=float, default=100.0, help="sustained: end-to-end p99 at most this")
    p.add_argument(
        "--full-ramp",
        action="store_true",
        help="run every step even after one is not sustained (CPU per role at every load)",
    )
    p.add_argument("--no-takeover", action="store_true", help="skip the kill -9 takeover measurement")
    p.add_argument("--drain-devices", type=int, default=60, help="backlog-drain capacity test: devices (0 = skip)")
    p.add_argument(
        "--drain-s",
        type=float,
        default=90.0,
        help="seconds of chunks per device in the backlog (> the session's 30-s start-up, or little is analysed)",
    )
    p.add_argument("--drain-timeout-s", type=float, default=300.0, help="give up a drain after this long")
    p.add_argument(
        "--live-devices", type=int, default=40, help="fixed live load for the 1-vs-2-worker comparison (0 = skip)"
    )
    p.add_argument("--live-s", type=float, default=30.0, help="seconds of the fixed live load")
    p.add_argument("--no-ramp", action="store_true", help="skip the live device ramp")
    p.add_argument("--fhir-patient-days", type=int, default=1000)
    p.add_argument("--fhir-bouts", type=int, default=40, help="walking bouts per day in the FHIR export")
    p.add_argument("--fhir-only", action="store_true", help="only the FHIR export (no engines needed)")
    p.add_argument("--out", type=Path, default=None, help="also write the records here (JSON)")
    p.add_argument("--work-dir", type=Path, default=Path("bench-out/serve_scale"))


def run(args) -> int:
    logging.basicConfig(level=logging.WARNING)
    args.work_dir.mkdir(parents=True, exist_ok=True)
    records: list[dict] = []
    if args.fhir_only:
        records += fhir_export(args.fhir_patient_days, args.fhir_bouts)
        return _write(args, records)
    if not args.database or not args.nats:
        from ..errors import KinetrackError

        raise KinetrackError("bench serve_scale needs --database postgresql://… and --nats nats://… (or --fhir-only)")
    chunks = device_chunks(
        int(max(args.step_s, args.drain_s, args.live_s, 40.0) + LIVE_WARMUP_S + LIVE_EMIT_EVERY_S) + 2
    )
    if not args.no_ramp:
        for n in (int(x) for x in args.workers.split(",")):
            measure(args, n, chunks, records)
    if args.live_devices:
        live_compare(args, chunks, records)
    if args.drain_devices:
        drain(args, chunks, records)
    by_w = {r["workers"]: r["value"] for r in records if r["metric"] == "devices"}
    if 1 in by_w and 2 in by_w and by_w[1]:
        records.append(record("two_worker_ratio", round(by_w[2] / by_w[1], 3), "ratio", one=by_w[1], two=by_w[2]))
    if args.fhir_patient_days:
        records += fhir_export(args.fhir_patient_days, args.fhir_bouts)
    return _write(args, records)


def _write(args, records: list[dict]) -> int:
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(records, indent=1))
    return 0
