"""Patients: list/search, create/update (admin), assignment to clinicians, live status,
epochs, events, daily summaries, completeness, report, devices. Every read of a patient's data
is audited; a patient the caller may not see answers 404."""

from __future__ import annotations

import secrets
import time
from datetime import datetime
from typing import Literal

from fastapi import APIRouter, Depends, Query, Request, Response
from fastapi.responses import HTMLResponse
from pydantic import BaseModel, Field, field_validator

from .. import views
from ..auth import new_token
from ..problems import Problem
from ..report import render_report
from .deps import ID_RE, audit, check_id, current_user, require, svc, visible_patient

router = APIRouter(tags=["patients"])
STREAMING_WITHIN_S = 30.0


def _tz(v: str) -> str:
    from zoneinfo import ZoneInfo

    try:
        ZoneInfo(v)
    except Exception:
        raise ValueError(f"unknown time zone {v!r}") from None
    return v


def _placement(v: str) -> str:
    from ...session.settings import known_placements

    if v not in known_placements():
        raise ValueError(f"unknown placement {v!r}")
    return v


def _profile(v: str) -> str:
    from ...calibrate.profile import builtin_profiles

    if v not in builtin_profiles():
        raise ValueError(f"unknown device profile {v!r}")
    return v


class PatientIn(BaseModel):
    id: str | None = Field(default=None, pattern=ID_RE.pattern)
    name: str = Field(min_length=1, max_length=200)
    tz: str = "UTC"
    placement: str = "lower_back"
    profile: str = "thesis-nelson2005"
    notes: str = Field(default="", max_length=10000)

    _v_tz = field_validator("tz")(_tz)
    _v_pl = field_validator("placement")(_placement)
    _v_pr = field_validator("profile")(_profile)


class PatientPatch(BaseModel):
    name: str | None = Field(default=None, min_length=1, max_length=200)
    tz: str | None = None
    placement: str | None = None
    profile: str | None = None
    notes: str | None = Field(default=None, max_length=10000)

    @field_validator("tz")
    @classmethod
    def _t(cls, v):
        return None if v is None else _tz(v)

    @field_validator("placement")
    @classmethod
    def _p(cls, v):
        return None if v is None else _placement(v)

    @field_validator("profile")
    @classmethod
    def _r(cls, v):
        return None if v is None else _profile(v)


class DeviceIn(BaseModel):
    id: str | None = Field(default=None, pattern=ID_RE.pattern)
    label: str = Field(default="", max_length=200)


def patient_view(s, p: dict) -> dict:
    return patient_views(s, [p])[0]


def patient_views(s, ps: list[dict]) -> list[dict]:
    """Patients as the API shows them; their state and open alerts come from one batched
    storage read for the whole list (a 1000-patient page is two queries, not 2000)."""
    act = s.storage.patient_activity([p["id"] for p in ps])
    now = time.time()
    out = []
    for p in ps:
        a = act[p["id"]]
        last = a["last_chunk_at"]
        if last is None:
            state = "never_seen"
        elif now - last <= STREAMING_WITHIN_S:
            state = "streaming"
        else:
            state = "offline"
        out.append(
            {
                "id": p["id"],
                "name": p["name"],
                "tz": p["tz"],
                "placement": p["placement"],
                "profile": p["profile"],
                "notes": p["notes"],
                "created_at": views.iso(p["created_at"]),
                "state": state,
                "last_data_at": views.iso(last),
                "open_alerts": a["open_alerts"],
            }
        )
    return out


def _t(v: str | None, name: str) -> float | None:
    if v is None:
        return None
    try:
        d = datetime.fromisoformat(v.replace("Z", "+00:00"))
    except ValueError:
        raise Problem(422, "validation", f"{name}: not an ISO-8601 time: {v!r}") from None
    if d.tzinfo is None:
        raise Problem(422, "validation", f"{name}: give a time zone (e.g. 2026-12-24T12:00:00Z)")
    return d.timestamp()


Limit = Query(100, ge=1, le=1000)


@router.get("/patients")
def list_patients(
    request: Request,
    q: str | None = Query(None, max_length=200),
    limit: int = Limit,
    cursor: str | None = None,
    user: dict = Depends(current_user),
) -> dict:
    s = svc(request)
    page = s.storage.list_patients(None if user["role"] == "admin" else user["username"], q, cursor, limit)
    audit(s, user, "patients.list", None, q=q, count=len(page.items))
    return {"items": patient_views(s, page.items), "next_cursor": page.next_cursor}


@router.post("/patients", status_code=201)
def create_patient(body: PatientIn, request: Request, user: dict = Depends(require("admin"))) -> dict:
    s = svc(request)
    pid = body.id or "p-" + secrets.token_hex(4)
    if s.storage.get_patient(pid) is not None:
        raise Problem(409, "exists", f"patient {pid!r} exists")
    p = s.storage.create_patient(pid, body.name, body.tz, body.placement, body.profile, body.notes)
    audit(s, user, "patient.create", pid)
    return patient_view(s, p)


@router.get("/patients/{pid}")
def get_patient(pid: str, request: Request, user: dict = Depends(current_user)) -> dict:
    s = svc(request)
    p = visible_patient(s, user, pid)
    audit(s, user, "patient.read", pid)
    view = patient_view(s, p)
    view["devices"] = [views.device(d) for d in s.storage.list_devices(pid, None, 1000).items]
    return view


@router.patch("/patients/{pid}")
def patch_patient(pid: str, body: PatientPatch, request: Request, user: dict = Depends(require("admin"))) -> dict:
    s = svc(request)
    visible_patient(s, user, pid)
    values = {k: v for k, v in body.model_dump().items() if v is not None}
    p = s.storage.update_patient(pid, **values)
    audit(s, user, "patient.update", pid, fields=sorted(values))
    return patient_view(s, p)


@router.put("/patients/{pid}/clinicians/{username}", status_code=204)
def assign(pid: str, username: str, request: Request, user: dict = Depends(require("admin"))) -> Response:
    s = svc(request)
    visible_patient(s, user, pid)
    if s.storage.get_user(username) is None:
        raise Problem(404, "not-found", f"no user {username!r}")
    s.storage.assign(pid, username)
    audit(s, user, "patient.assign", pid, username=username)
    return Response(status_code=204)


@router.delete("/patients/{pid}/clinicians/{username}", status_code=204)
def unassign(pid: str, username: str, request: Request, user: dict = Depends(require("admin"))) -> Response:
    s = svc(request)
    visible_patient(s, user, pid)
    s.storage.unassign(pid, username)
    audit(s, user, "patient.unassign", pid, username=username)
    return Response(status_code=204)


@router.get("/patients/{pid}/status")
def status(pid: str, request: Request, user: dict = Depends(current_user)) -> dict:
    s = svc(request)
    p = visible_patient(s, user, pid)
    audit(s, user, "patient.status", pid)
    view = patient_view(s, p)
    live = dict(s.pool.status.get(pid, {}))
    devs = s.storage.list_devices(pid, None, 1000).items
    hb = max((d["last_heartbeat_at"] for d in devs if d["last_heartbeat_at"]), default=None)
    sample_utc = live.pop("sample_utc", None)
    return {
        "patient_id": pid,
        "state": view["state"],
        "last_data_at": view["last_data_at"],
        "last_heartbeat_at": views.iso(hb),
        "sample_time": views.iso(sample_utc),
        "lag_s": None if sample_utc is None else max(0.0, time.time() - sample_utc),
        **{
            k: live.get(k)
            for k in (
                "device_time_s",
                "posture",
                "enmo_mg",
                "posture_now",
                "enmo_mg_now",
                "nonwear",
                "quat",
                "down",
                "ack_seq",
                "analysed_seq",
                "qc",
            )
        },
    }


@router.get("/patients/{pid}/epochs")
def epochs(
    pid: str,
    request: Request,
    kind: Literal["enmo_epoch", "posture_epoch"] | None = None,
    since: str | None = None,
    until: str | None = None,
    limit: int = Limit,
    cursor: str | None = None,
    user: dict = Depends(current_user),
) -> dict:
    s = svc(request)
    visible_patient(s, user, pid)
    page = s.storage.list_epochs(pid, kind, _t(since, "since"), _t(until, "until"), cursor, limit)
    audit(s, user, "patient.epochs", pid, kind=kind, since=since, until=until)
    return {"items": [views.epoch(e) for e in page.items], "next_cursor": page.next_cursor}


@router.get("/patients/{pid}/events")
def events(
    pid: str,
    request: Request,
    since: str | None = None,
    until: str | None = None,
    limit: int = Limit,
    cursor: str | None = None,
    user: dict = Depends(current_user),
) -> dict:
    s = svc(request)
    visible_patient(s, user, pid)
    page = s.storage.list_events(pid, _t(since, "since"), _t(until, "until"), cursor, limit)
    audit(s, user, "patient.events", pid, since=since, until=until)
    return {"items": [views.event(e) for e in page.items], "next_cursor": page.next_cursor}


DAY = Query(None, pattern=r"^\d{4}-\d{2}-\d{2}$")


@router.get("/patients/{pid}/days")
def days(
    pid: str,
    request: Request,
    day_from: str | None = DAY,
    day_to: str | None = DAY,
    limit: int = Limit,
    cursor: str | None = None,
    user: dict = Depends(current_user),
) -> dict:
    s = svc(request)
    visible_patient(s, user, pid)
    page = s.storage.list_days(pid, day_from, day_to, cursor, limit)
    audit(s, user, "patient.days", pid, day_from=day_from, day_to=day_to)
    return {"items": [{"day": d["day"], "data": d["data"]} for d in page.items], "next_cursor": page.next_cursor}


@router.get("/patients/{pid}/completeness")
def completeness(
    pid: str, request: Request, limit: int = Limit, cursor: str | None = None, user: dict = Depends(current_user)
) -> dict:
    s = svc(request)
    visible_patient(s, user, pid)
    page = s.storage.list_completeness(pid, cursor, limit)
    audit(s, user, "patient.completeness", pid)
    return {
        "items": [
            {
                "day": c["day"],
                "expected_s": 86400.0,
                "received_s": c["received_s"],
                "fraction": min(1.0, c["received_s"] / 86400.0),
            }
            for c in page.items
        ],
        "next_cursor": page.next_cursor,
    }


@router.get("/patients/{pid}/report", response_class=HTMLResponse)
def report(
    pid: str, request: Request, day_from: str | None = DAY, day_to: str | None = DAY, user: dict = Depends(current_user)
) -> HTMLResponse:
    s = svc(request)
    p = visible_patient(s, user, pid)
    days_rows = s.storage.list_days(pid, day_from, day_to, None, 1000).items
    alerts = s.storage.list_alerts([pid], limit=1000).items
    audit(s, user, "patient.report", pid, day_from=day_from, day_to=day_to)
    html = render_report(p, days_rows, [views.alert(a) for a in alerts], day_from, day_to)
    return HTMLResponse(html, headers={"Content-Disposition": f'attachment; filename="kinetrack-{pid}.html"'})


@router.get("/patients/{pid}/devices")
def devices(
    pid: str, request: Request, limit: int = Limit, cursor: str | None = None, user: dict = Depends(current_user)
) -> dict:
    s = svc(request)
    visible_patient(s, user, pid)
    page = s.storage.list_devices(pid, cursor, limit)
    audit(s, user, "patient.devices", pid)
    return {
        "items": [views.device(d, s.storage.list_streams(did=d["id"])) for d in page.items],
        "next_cursor": page.next_cursor,
    }


@router.post("/patients/{pid}/devices", status_code=201)
def add_device(pid: str, body: DeviceIn, request: Request, user: dict = Depends(require("admin"))) -> dict:
    s = svc(request)
    visible_patient(s, user, pid)
    did = body.id or "d-" + secrets.token_hex(4)
    if s.storage.get_device(did) is not None:
        raise Problem(409, "exists", f"device {did!r} exists")
    token, h = new_token("ktd")
    d = s.storage.create_device(did, pid, body.label, h)
    audit(s, user, "device.create", pid, device_id=did)
    return {**views.device(d), "token": token}


@router.get("/devices/{did}", tags=["devices"])
def get_device(did: str, request: Request, user: dict = Depends(current_user)) -> dict:
    s = svc(request)
    d = s.storage.get_device(check_id(did, "device"))
    if d is None:
        raise Problem(404, "not-found", f"no device {did!r}")
    visible_patient(s, user, d["patient_id"])
    audit(s, user, "device.read", d["patient_id"], device_id=did)
    return views.device(d, s.storage.list_streams(did=did))


@router.delete("/devices/{did}/token", status_code=204, tags=["devices"])
def revoke(did: str, request: Request, user: dict = Depends(require("admin"))) -> Response:
    s = svc(request)
    d = s.storage.get_device(check_id(did, "device"))
    if d is None:
        raise Problem(404, "not-found", f"no device {did!r}")
    s.storage.set_device_token(did, None)
    s.device_cache_clear()
    audit(s, user, "device.revoke", d["patient_id"], device_id=did)
    return Response(status_code=204)


@router.post("/devices/{did}/token", tags=["devices"])
def reissue(did: str, request: Request, user: dict = Depends(require("admin"))) -> dict:
    s = svc(request)
    d = s.storage.get_device(check_id(did, "device"))
    if d is None:
        raise Problem(404, "not-found", f"no device {did!r}")
    token, h = new_token("ktd")
    s.storage.set_device_token(did, h)
    s.device_cache_clear()
    audit(s, user, "device.token", d["patient_id"], device_id=did)
    return {"token": token}
