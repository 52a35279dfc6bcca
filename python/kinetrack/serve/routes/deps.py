"""Request dependencies: the service, who is asking (user token or cookie; device token), role
checks, per-patient access (a patient you may not see does not exist: 404), and audit."""

from __future__ import annotations

import asyncio
import re
import time

from fastapi import Depends, Request

from ..auth import role_at_least, token_hash
from ..problems import Problem

COOKIE = "kinetrack_session"
ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")
STREAM_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$")


def svc(request: Request):
    return request.app.state.svc


def bearer(request: Request) -> str | None:
    h = request.headers.get("authorization", "")
    if h[:7].lower() == "bearer ":
        return h[7:].strip() or None
    return None


def user_from_token(service, token: str | None) -> dict:
    if not token:
        raise Problem(
            401,
            "unauthenticated",
            "sign in first (Authorization: Bearer <token> or the session cookie)",
            {"WWW-Authenticate": "Bearer"},
        )
    row = service.storage.get_token(token_hash(token))
    if row is None or row["revoked"]:
        raise Problem(401, "unauthenticated", "the token is not valid", {"WWW-Authenticate": "Bearer"})
    if row["expires_at"] <= time.time():
        raise Problem(401, "session-expired", "the session has expired; sign in again", {"WWW-Authenticate": "Bearer"})
    user = service.storage.get_user(row["username"])
    if user is None or user["disabled"]:
        raise Problem(401, "unauthenticated", "the account is disabled", {"WWW-Authenticate": "Bearer"})
    user = dict(user)
    user.pop("password_hash", None)
    return user


def current_user(request: Request) -> dict:
    return user_from_token(svc(request), bearer(request) or request.cookies.get(COOKIE))


def require(role: str):
    def dep(user: dict = Depends(current_user)) -> dict:
        if not role_at_least(user["role"], role):
            raise Problem(403, "forbidden", f"this needs the {role} role")
        return user

    return dep


def check_id(value: str, what: str) -> str:
    if not ID_RE.match(value or ""):
        raise Problem(404, "not-found", f"no {what} {value!r}")
    return value


def visible_patient(service, user: dict, pid: str) -> dict:
    """The patient, if `user` may see it; otherwise 404 exactly as for a patient that does not exist."""
    p = service.storage.get_patient(pid) if ID_RE.match(pid or "") else None
    if p is None or (user["role"] != "admin" and not service.storage.is_assigned(pid, user["username"])):
        raise Problem(404, "not-found", f"no patient {pid!r}")
    return p


def visible_ids(service, user: dict) -> list[str] | None:
    """Patient ids `user` may see (None: all)."""
    if user["role"] == "admin":
        return None
    out, cursor = [], None
    while True:
        page = service.storage.patients_of(user["username"], cursor, 1000)
        out += [r["patient_id"] for r in page.items]
        cursor = page.next_cursor
        if cursor is None:
            return out


def audit(service, user: dict | str, action: str, pid: str | None, **detail) -> None:
    actor = user if isinstance(user, str) else f"user:{user['username']}"
    service.storage.append_audit(actor, action, pid, detail)


def _device_token_hash(request: Request) -> str:
    token = bearer(request)
    if not token:
        raise Problem(
            401,
            "unauthenticated",
            "a device token is required (Authorization: Bearer <token>)",
            {"WWW-Authenticate": "Bearer"},
        )
    return token_hash(token)


def _valid_device(dev: dict | None) -> dict:
    if dev is None or dev["revoked"]:
        raise Problem(
            401, "unauthenticated", "the device token is not valid or was revoked", {"WWW-Authenticate": "Bearer"}
        )
    return dev


def device_from_token(request: Request) -> dict:
    return _valid_device(svc(request).device_cache_get(_device_token_hash(request)))


async def device_from_token_async(request: Request) -> dict:
    """`device_from_token` for the chunk upload, on the event loop: a cached token (every
    chunk after a device's first) needs no database read, so no hop to a worker thread."""
    service, h = svc(request), _device_token_hash(request)
    hit, dev = service.device_cache_peek(h)
    if not hit:
        dev = await asyncio.to_thread(service.device_cache_get, h)
    return _valid_device(dev)


def own_device(did: str, dev: dict) -> None:
    if dev["id"] != did:
        raise Problem(403, "forbidden", "this device token may only upload for its own device")


def page_args(limit: int, cursor: str | None) -> tuple[int, str | None]:
    return max(1, min(int(limit), 1000)), cursor
