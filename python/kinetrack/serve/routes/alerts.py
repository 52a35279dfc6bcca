"""Alerts (list, one, acknowledge, resolve, snooze), rules, webhooks, audit, metrics."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Path, Query, Request, Response
from pydantic import BaseModel, Field

from .. import views
from ..problems import Problem
from .deps import audit, current_user, require, svc, visible_ids, visible_patient
from .patients import Limit, _t

router = APIRouter()
Id = Annotated[int, Path(ge=1, le=(1 << 62))]


class NoteIn(BaseModel):
    note: str = Field(default="", max_length=5000)


class SnoozeIn(BaseModel):
    minutes: float = Field(gt=0, le=1440)
    note: str = Field(default="", max_length=5000)


class WebhookIn(BaseModel):
    url: str = Field(pattern=r"^https?://", max_length=2000)
    secret: str = Field(min_length=16, max_length=200)
    events: list[
        Literal["alert.new", "alert.acknowledged", "alert.resolved", "alert.snoozed", "alert.escalated", "*"]
    ] = ["*"]


def _alert_for(s, user: dict, aid: int) -> dict:
    a = s.storage.get_alert(aid)
    if a is None:
        raise Problem(404, "not-found", f"no alert {aid}")
    try:
        visible_patient(s, user, a["patient_id"])
    except Problem:
        raise Problem(404, "not-found", f"no alert {aid}") from None
    return a


@router.get("/alerts", tags=["alerts"])
def list_alerts(
    request: Request,
    state: Literal["new", "acknowledged", "resolved"] | None = None,
    severity: Literal["info", "warning", "urgent"] | None = None,
    patient_id: str | None = None,
    since: str | None = None,
    until: str | None = None,
    limit: int = Limit,
    cursor: str | None = None,
    user: dict = Depends(current_user),
) -> dict:
    s = svc(request)
    ids = visible_ids(s, user)
    if patient_id is not None:
        visible_patient(s, user, patient_id)
        ids = [patient_id]
    page = s.storage.list_alerts(ids, state, severity, _t(since, "since"), _t(until, "until"), cursor, limit)
    audit(s, user, "alerts.list", patient_id, state=state, count=len(page.items))
    return {"items": [views.alert(a) for a in page.items], "next_cursor": page.next_cursor}


@router.get("/patients/{pid}/alerts", tags=["alerts"])
def patient_alerts(
    pid: str,
    request: Request,
    state: Literal["new", "acknowledged", "resolved"] | None = None,
    since: str | None = None,
    until: str | None = None,
    limit: int = Limit,
    cursor: str | None = None,
    user: dict = Depends(current_user),
) -> dict:
    s = svc(request)
    visible_patient(s, user, pid)
    page = s.storage.list_alerts([pid], state, None, _t(since, "since"), _t(until, "until"), cursor, limit)
    audit(s, user, "alerts.list", pid, state=state, count=len(page.items))
    return {"items": [views.alert(a) for a in page.items], "next_cursor": page.next_cursor}


@router.get("/alerts/{aid}", tags=["alerts"])
def get_alert(aid: Id, request: Request, user: dict = Depends(current_user)) -> dict:
    s = svc(request)
    a = _alert_for(s, user, aid)
    audit(s, user, "alert.read", a["patient_id"], alert_id=aid)
    return views.alert(a)


def _act(request: Request, aid: int, user: dict, action: str, note: str, minutes: float | None = None) -> dict:
    s = svc(request)
    a = _alert_for(s, user, aid)
    if action == "acknowledged" and a["state"] != "new":
        raise Problem(409, "wrong-state", f"alert {aid} is {a['state']}, not new")
    if action == "resolved" and a["state"] == "resolved":
        raise Problem(409, "wrong-state", f"alert {aid} is already resolved")
    a = s.alerts.act(aid, user["username"], action, note, minutes)
    audit(s, user, f"alert.{action}", a["patient_id"], alert_id=aid, note=note)
    return views.alert(a)


@router.post("/alerts/{aid}/acknowledge", tags=["alerts"])
def acknowledge(aid: Id, body: NoteIn, request: Request, user: dict = Depends(require("clinician"))) -> dict:
    return _act(request, aid, user, "acknowledged", body.note)


@router.post("/alerts/{aid}/resolve", tags=["alerts"])
def resolve(aid: Id, body: NoteIn, request: Request, user: dict = Depends(require("clinician"))) -> dict:
    return _act(request, aid, user, "resolved", body.note)


@router.post("/alerts/{aid}/snooze", tags=["alerts"])
def snooze(aid: Id, body: SnoozeIn, request: Request, user: dict = Depends(require("clinician"))) -> dict:
    return _act(request, aid, user, "snoozed", body.note, body.minutes)


def _params(rule) -> dict:
    """A rule's plain parameters (numbers, strings, flags), not its running state objects."""
    return {k: v for k, v in vars(rule).items() if not k.startswith("_") and isinstance(v, (int, float, str, bool))}


@router.get("/rules", tags=["alerts"])
def rules(request: Request, limit: int = Limit, cursor: str | None = None, user: dict = Depends(current_user)) -> dict:
    from ...analyse.rules import default_rules

    shipped = {r.name for r in default_rules()}
    items = [
        {"name": r.name, "source": "shipped" if r.name in shipped else "user", "params": _params(r)}
        for r in svc(request).rule_objects()
    ]
    for name in ("no_data", "not_worn", "link_loss"):
        items.append({"name": name, "source": "device-health", "params": {}})
    return {"items": items[:limit], "next_cursor": None}


@router.get("/webhooks", tags=["webhooks"])
def list_webhooks(
    request: Request, limit: int = Limit, cursor: str | None = None, user: dict = Depends(require("admin"))
) -> dict:
    page = svc(request).storage.list_webhooks(cursor, limit)
    return {
        "items": [
            {"id": w["id"], "url": w["url"], "events": w["events"], "created_at": views.iso(w["created_at"])}
            for w in page.items
        ],
        "next_cursor": page.next_cursor,
    }


@router.post("/webhooks", status_code=201, tags=["webhooks"])
def add_webhook(body: WebhookIn, request: Request, user: dict = Depends(require("admin"))) -> dict:
    s = svc(request)
    w = s.storage.add_webhook(body.url, body.secret, list(body.events))
    audit(s, user, "webhook.create", None, url=body.url)
    return {"id": w["id"], "url": w["url"], "events": w["events"], "created_at": views.iso(w["created_at"])}


@router.delete("/webhooks/{wid}", status_code=204, tags=["webhooks"])
def delete_webhook(wid: Id, request: Request, user: dict = Depends(require("admin"))) -> Response:
    s = svc(request)
    if not s.storage.delete_webhook(wid):
        raise Problem(404, "not-found", f"no webhook {wid}")
    audit(s, user, "webhook.delete", None, id=wid)
    return Response(status_code=204)


@router.get("/audit", tags=["audit"])
def list_audit(
    request: Request,
    patient_id: str | None = Query(None, max_length=64),
    actor: str | None = Query(None, max_length=100),
    since: str | None = None,
    until: str | None = None,
    limit: int = Limit,
    cursor: str | None = None,
    user: dict = Depends(require("admin")),
) -> dict:
    s = svc(request)
    page = s.storage.list_audit(patient_id, actor, _t(since, "since"), _t(until, "until"), cursor, limit)
    return {"items": [views.audit(a) for a in page.items], "next_cursor": page.next_cursor}


@router.get("/audit/verify", tags=["audit"])
def verify_audit(request: Request, user: dict = Depends(require("admin"))) -> dict:
    return svc(request).storage.verify_audit()


@router.get("/metrics", tags=["health"])
def metrics(
    request: Request,
    reset: bool = False,
    exclude_patient: str | None = Query(None, max_length=64),
    user: dict = Depends(require("admin")),
) -> dict:
    """Counters and the chunk arrival → analysed latency; `reset` starts a new latency window."""
    s = svc(request)
    out = s.metrics(exclude_patient)
    if reset:
        s.pool.latency_s.clear()
    return out
