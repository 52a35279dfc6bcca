"""`kinetrack export fhir REPORT_DIR --patient ID --start ISO [-o bundle.json] [--post URL]`:
the daily figures, walking bouts and alerts of a `kinetrack report` folder as a FHIR R4
transaction Bundle (conditional creates: posting it again creates no duplicates), written to a
file and/or posted to a FHIR server."""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

log = logging.getLogger(__name__)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="export results to other systems (FHIR R4)", description=__doc__)
    fmt = p.add_subparsers(dest="format", metavar="FORMAT")
    f = fmt.add_parser("fhir", help="FHIR R4 transaction Bundle of a report folder", description=__doc__)
    f.add_argument("report", metavar="REPORT_DIR", help="output folder of `kinetrack report`")
    f.add_argument("--patient", required=True, help="kinetrack patient id, or a FHIR reference such as Patient/123")
    f.add_argument(
        "--start",
        default=None,
        help="recording start (time 0) as ISO 8601 with offset, e.g. 2026-03-01T08:00:00+01:00; "
        "default: the recording's meta.json start_time_utc",
    )
    f.add_argument(
        "--day-offset-s",
        type=float,
        default=None,
        help="seconds after local midnight at time 0 as the report cut its days (default: the start's time of day)",
    )
    f.add_argument("--sensor-id", default="sensor", help="device id of the sensor (Device identifier)")
    f.add_argument("--sensor-name", default="kinetrack IMU")
    f.add_argument("--gateway-id", default=None, help="device id of the gateway (adds a gateway Device)")
    f.add_argument("-o", "--out", default=None, help="write the Bundle here (JSON)")
    f.add_argument("--post", metavar="URL", default=None, help="POST the transaction to this FHIR server base URL")
    f.add_argument("--token-env", default=None, help="name of an environment variable holding a bearer token")
    f.set_defaults(func=run_fhir)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def run_fhir(args: argparse.Namespace) -> int:
    import os

    from ..errors import KinetrackError
    from ..export import fhir

    days, bouts, alerts = fhir.read_report(args.report)
    if args.start:
        start = fhir.parse_start(args.start)
    else:
        start = fhir.recording_start(args.report)
        if start is None:
            raise KinetrackError("no --start given and no meta.json with start_time_utc beside the report")
    if not args.out and not args.post:
        raise KinetrackError("nothing to do: give -o FILE and/or --post URL")
    inp = fhir.ExportInput(
        patient=args.patient,
        start=start,
        days=days,
        bouts=bouts,
        alerts=alerts,
        sensor=fhir.DeviceInfo(args.sensor_id, args.sensor_name, "sensor"),
        gateway=fhir.DeviceInfo(args.gateway_id, f"gateway {args.gateway_id}", "gateway") if args.gateway_id else None,
        day_offset_s=args.day_offset_s,
    )
    bundle = fhir.build_bundle(inp)
    n = len(bundle["entry"])
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(bundle, indent=1))
        print(f"wrote {out} ({n} entries)")
    if args.post:
        token = os.environ.get(args.token_env) if args.token_env else None
        if args.token_env and not token:
            raise KinetrackError(f"environment variable {args.token_env} is empty or unset")
        reply = fhir.post_bundle(args.post, bundle, token=token)
        statuses = [e.get("response", {}).get("status", "") for e in reply.get("entry", [])]
        created = sum(s.startswith("201") for s in statuses)
        print(f"posted {n} entries to {args.post}: {created} created, {len(statuses) - created} already there")
    return 0
