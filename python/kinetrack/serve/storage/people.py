"""`Storage`'s users, login tokens, patients and patient–user assignments."""

from __future__ import annotations

import time
from typing import Any

from sqlalchemy import func, or_, select, update

from . import schema as s
from .base import Page, StorageBase


class PeopleQueries(StorageBase):
    """Users, tokens, patients and assignments."""

    # -- users and tokens ----------------------------------------------------------------------
    def create_user(self, username: str, password_hash: str, role: str, display_name: str = "") -> dict:
        with self.engine.begin() as c:
            c.execute(
                s.users.insert().values(
                    username=username,
                    password_hash=password_hash,
                    role=role,
                    display_name=display_name,
                    disabled=False,
                    created_at=time.time(),
                )
            )
        return self.get_user(username)

    def get_user(self, username: str) -> dict | None:
        return self._one(select(s.users).where(s.users.c.username == username))

    def update_user(self, username: str, **values: Any) -> dict | None:
        if values:
            with self.engine.begin() as c:
                c.execute(update(s.users).where(s.users.c.username == username).values(**values))
        return self.get_user(username)

    def list_users(self, cursor: str | None = None, limit: int = 100) -> Page:
        return self._page(select(s.users), [s.users.c.username], ["username"], cursor, limit)

    def count_users(self) -> int:
        with self.engine.connect() as c:
            return int(c.execute(select(func.count()).select_from(s.users)).scalar_one())

    def add_token(self, token_hash: str, username: str, expires_at: float) -> None:
        with self.engine.begin() as c:
            c.execute(
                s.auth_tokens.insert().values(
                    token_hash=token_hash,
                    username=username,
                    created_at=time.time(),
                    expires_at=expires_at,
                    revoked=False,
                )
            )

    def get_token(self, token_hash: str) -> dict | None:
        return self._one(select(s.auth_tokens).where(s.auth_tokens.c.token_hash == token_hash))

    def revoke_token(self, token_hash: str) -> None:
        with self.engine.begin() as c:
            c.execute(update(s.auth_tokens).where(s.auth_tokens.c.token_hash == token_hash).values(revoked=True))

    # -- patients ------------------------------------------------------------------------------
    def create_patient(self, pid: str, name: str, tz: str, placement: str, profile: str, notes: str = "") -> dict:
        with self.engine.begin() as c:
            c.execute(
                s.patients.insert().values(
                    id=pid, name=name, tz=tz, placement=placement, profile=profile, notes=notes, created_at=time.time()
                )
            )
        return self.get_patient(pid)

    def get_patient(self, pid: str) -> dict | None:
        return self._one(select(s.patients).where(s.patients.c.id == pid))

    def update_patient(self, pid: str, **values: Any) -> dict | None:
        if values:
            with self.engine.begin() as c:
                c.execute(update(s.patients).where(s.patients.c.id == pid).values(**values))
        return self.get_patient(pid)

    def list_patients(
        self, visible_to: str | None = None, q: str | None = None, cursor: str | None = None, limit: int = 100
    ) -> Page:
        """Patients (all, or those assigned to `visible_to`), optionally matching `q` in id/name."""
        stmt = select(s.patients)
        if visible_to is not None:
            stmt = stmt.where(
                s.patients.c.id.in_(select(s.assignments.c.patient_id).where(s.assignments.c.username == visible_to))
            )
        if q:
            like = "%" + q.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_") + "%"
            stmt = stmt.where(or_(s.patients.c.id.ilike(like, escape="\\"), s.patients.c.name.ilike(like, escape="\\")))
        return self._page(stmt, [s.patients.c.id], ["id"], cursor, limit)

    def assign(self, pid: str, username: str) -> None:
        with self.engine.begin() as c:
            c.execute(self._insert(s.assignments, ["patient_id", "username"]).values(patient_id=pid, username=username))

    def unassign(self, pid: str, username: str) -> None:
        with self.engine.begin() as c:
            c.execute(
                s.assignments.delete().where(
                    (s.assignments.c.patient_id == pid) & (s.assignments.c.username == username)
                )
            )

    def is_assigned(self, pid: str, username: str) -> bool:
        return (
            self._one(
                select(s.assignments).where(
                    (s.assignments.c.patient_id == pid) & (s.assignments.c.username == username)
                )
            )
            is not None
        )

    def patients_of(self, username: str, cursor: str | None = None, limit: int = 100) -> Page:
        stmt = select(s.assignments.c.patient_id).where(s.assignments.c.username == username)
        return self._page(stmt, [s.assignments.c.patient_id], ["patient_id"], cursor, limit)

    def users_of(self, pid: str) -> list[str]:
        with self.engine.connect() as c:
            return [r[0] for r in c.execute(select(s.assignments.c.username).where(s.assignments.c.patient_id == pid))]
