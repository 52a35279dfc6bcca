"""Read-only FHIR R4 facade of the service (`/fhir/...`, mounted under the API prefix): the same
resources as `kinetrack export fhir` (export/fhir.py; docs/fhir.md), built from what the service
stored — daily summaries, walking bouts and alerts — for a patient the caller may see.

* `GET /fhir/metadata` — the CapabilityStatement;
* `GET /fhir/{Observation|Device|DetectedIssue|Flag}?patient=ID` — a searchset Bundle;
* `GET /fhir/Patient/{ID}/$everything` — all of them.

Each read is audited like the other patient reads; a patient you may not see answers 404.
Nothing is written: record systems import with `kinetrack export fhir --post` or by reading here."""

from __future__ import annotations

import json
from datetime import datetime, timedelta
from zoneinfo import ZoneInfo

from fastapi import APIRouter, Depends, Query, Request, Response

from .. import __version__
from ..export import fhir
from .routes.deps import audit, current_user, svc, visible_patient

router = APIRouter(prefix="/fhir", tags=["fhir"])
TYPES = ("Observation", "Device", "DetectedIssue", "Flag")
MEDIA = "application/fhir+json"
MAX_ROWS = 100_000


def _json(doc: dict, status: int = 200) -> Response:
    return Response(json.dumps(doc, separators=(",", ":")), status_code=status, media_type=MEDIA)


def _all(page_fn) -> list[dict]:
    out, cursor = [], None
    while len(out) < MAX_ROWS:
        page = page_fn(cursor)
        out += page.items
        cursor = page.next_cursor
        if cursor is None:
            break
    return out


def patient_bundle(service, pid: str, patient: dict) -> dict:
    """The transaction-shaped Bundle of everything stored for `pid`."""
    st = service.storage
    tz = ZoneInfo(patient.get("tz") or "UTC")
    days = []
    for d in _all(lambda c: st.list_days(pid, None, None, c, 1000)):
        d0 = datetime.fromisoformat(d["day"]).replace(tzinfo=tz)
        days.append((d0, (d0 + timedelta(days=1)).replace(tzinfo=tz), d["data"]))
    bouts = []
    for e in _all(lambda c: st.list_events(pid, None, None, c, 1000)):
        if e["kind"] != "bout":
            continue
        data = e["data"] or {}
        t0_utc = e["time_utc"] - (e.get("time_s") or 0.0)  # device time 0 on the UTC clock
        start = data.get("start_s", e.get("time_s"))
        end = data.get("end_s", start)
        if start is None or end is None:
            continue
        b0 = datetime.fromtimestamp(t0_utc + float(start), tz)
        b1 = datetime.fromtimestamp(t0_utc + float(end), tz)
        bouts.append((b0, b1, fhir._finite(data.get("n_steps"))))
    alerts = [
        (datetime.fromtimestamp(a["event_time"], tz), a)
        for a in _all(lambda c: st.list_alerts([pid], cursor=c, limit=1000))
    ]
    devices = st.list_devices(pid, None, 1000).items
    dev = devices[0] if devices else {"id": f"{pid}-sensor", "label": ""}
    sensor = fhir.DeviceInfo(dev["id"], dev.get("label") or f"sensor {dev['id']}", "sensor")
    return fhir.bundle_from_records(f"Patient/{pid}", days, bouts, alerts, sensor)


def _base(request: Request) -> str:
    return str(request.url).split("/fhir/", 1)[0] + "/fhir"


@router.get("/metadata")
def metadata(request: Request) -> Response:
    return _json(
        {
            "resourceType": "CapabilityStatement",
            "status": "active",
            "date": "2026-12-24",
            "kind": "instance",
            "software": {"name": "kinetrack", "version": __version__},
            "implementation": {"description": "kinetrack read-only FHIR facade", "url": _base(request)},
            "fhirVersion": "4.0.1",
            "format": [MEDIA],
            "rest": [
                {
                    "mode": "server",
                    "resource": [
                        {
                            "type": t,
                            "interaction": [{"code": "search-type"}],
                            "searchParam": [{"name": "patient", "type": "reference"}],
                        }
                        for t in TYPES
                    ],
                }
            ],
        }
    )


@router.get("/Patient/{pid}/$everything")
def everything(pid: str, request: Request, user: dict = Depends(current_user)) -> Response:
    s = svc(request)
    p = visible_patient(s, user, pid)
    audit(s, user, "fhir.everything", pid)
    return _json(fhir.as_searchset(patient_bundle(s, pid, p), _base(request)))


@router.get("/{rtype}")
def search(
    rtype: str, request: Request, patient: str = Query(..., min_length=1), user: dict = Depends(current_user)
) -> Response:
    if rtype not in TYPES:
        issue = {"severity": "error", "code": "not-supported", "diagnostics": f"resource type {rtype!r} is not served"}
        return _json({"resourceType": "OperationOutcome", "issue": [issue]}, 404)
    pid = patient.removeprefix("Patient/")
    s = svc(request)
    p = visible_patient(s, user, pid)
    audit(s, user, "fhir.search", pid, type=rtype)
    return _json(fhir.as_searchset(patient_bundle(s, pid, p), _base(request), {rtype}))
