"""Sign-in, sign-out, who am I; user accounts (admin)."""

from __future__ import annotations

import time
from typing import Literal

from fastapi import APIRouter, Depends, Request, Response
from pydantic import BaseModel, Field

from .. import views
from ..auth import hash_password, new_token, token_hash, verify_password
from ..problems import Problem
from .deps import COOKIE, ID_RE, audit, bearer, current_user, require, svc

router = APIRouter()
Role = Literal["admin", "clinician", "viewer"]


class LoginIn(BaseModel):
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=1024)


class UserIn(BaseModel):
    username: str = Field(pattern=ID_RE.pattern)
    password: str = Field(min_length=8, max_length=1024)
    role: Role
    display_name: str = Field(default="", max_length=200)


class UserPatch(BaseModel):
    password: str | None = Field(default=None, min_length=8, max_length=1024)
    role: Role | None = None
    display_name: str | None = Field(default=None, max_length=200)
    disabled: bool | None = None


@router.post("/auth/login", tags=["auth"])
def login(body: LoginIn, request: Request, response: Response) -> dict:
    s = svc(request)
    key = f"{body.username}\n{request.client.host if request.client else '-'}"
    wait = s.limiter.retry_after(key)
    if wait > 0:
        raise Problem(
            429, "rate-limited", f"too many failed sign-ins; retry in {wait:.0f} s", {"Retry-After": str(int(wait) + 1)}
        )
    user = s.storage.get_user(body.username)
    ok = verify_password(user["password_hash"] if user else None, body.password)
    if not ok or user is None or user["disabled"]:
        s.limiter.failed(key)
        audit(s, f"anonymous:{body.username[:64]}", "login.failed", None)
        raise Problem(401, "bad-credentials", "wrong username or password")
    s.limiter.succeeded(key)
    token, h = new_token()
    expires = time.time() + s.config.token_ttl_s
    s.storage.add_token(h, user["username"], expires)
    audit(s, user, "login", None)
    response.set_cookie(
        COOKIE,
        token,
        max_age=int(s.config.token_ttl_s),
        httponly=True,
        samesite="strict",
        secure=request.url.scheme == "https",
        path="/",
    )
    return {"token": token, "expires_at": views.iso(expires), "user": views.user(user)}


@router.post("/auth/logout", status_code=204, tags=["auth"])
def logout(request: Request, response: Response, user: dict = Depends(current_user)) -> Response:
    s = svc(request)
    token = bearer(request) or request.cookies.get(COOKIE)
    s.storage.revoke_token(token_hash(token))
    audit(s, user, "logout", None)
    r = Response(status_code=204)
    r.delete_cookie(COOKIE, path="/")
    return r


@router.get("/auth/me", tags=["auth"])
def me(user: dict = Depends(current_user)) -> dict:
    return views.user(user)


@router.get("/users", tags=["users"])
def list_users(
    request: Request, limit: int = 100, cursor: str | None = None, user: dict = Depends(require("admin"))
) -> dict:
    page = svc(request).storage.list_users(cursor, limit)
    return {"items": [views.user(u) for u in page.items], "next_cursor": page.next_cursor}


@router.post("/users", status_code=201, tags=["users"])
def create_user(body: UserIn, request: Request, user: dict = Depends(require("admin"))) -> dict:
    s = svc(request)
    if s.storage.get_user(body.username) is not None:
        raise Problem(409, "exists", f"user {body.username!r} exists")
    u = s.storage.create_user(body.username, hash_password(body.password), body.role, body.display_name)
    audit(s, user, "user.create", None, username=body.username, role=body.role)
    return views.user(u)


@router.patch("/users/{username}", tags=["users"])
def patch_user(username: str, body: UserPatch, request: Request, user: dict = Depends(require("admin"))) -> dict:
    s = svc(request)
    if s.storage.get_user(username) is None:
        raise Problem(404, "not-found", f"no user {username!r}")
    values = {k: v for k, v in body.model_dump().items() if v is not None and k != "password"}
    if body.password is not None:
        values["password_hash"] = hash_password(body.password)
    u = s.storage.update_user(username, **values)
    audit(s, user, "user.update", None, username=username, fields=sorted(k for k in values if k != "password_hash"))
    return views.user(u)


@router.get("/users/{username}/patients", tags=["users"])
def user_patients(
    username: str, request: Request, limit: int = 100, cursor: str | None = None, user: dict = Depends(require("admin"))
) -> dict:
    s = svc(request)
    if s.storage.get_user(username) is None:
        raise Problem(404, "not-found", f"no user {username!r}")
    page = s.storage.patients_of(username, cursor, limit)
    return {"items": [r["patient_id"] for r in page.items], "next_cursor": page.next_cursor}
