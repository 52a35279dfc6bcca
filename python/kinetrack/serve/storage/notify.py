"""`Storage`'s webhooks with their delivery queue, and the hash-chained audit log."""

from __future__ import annotations

import time
from typing import Any

from sqlalchemy import select, update

from . import schema as s
from .base import Page, StorageBase, _row, _time_range, audit_hash, canonical_json


class NotifyQueries(StorageBase):
    """Webhooks, deliveries and the audit log."""

    # -- webhooks ------------------------------------------------------------------------------
    def add_webhook(self, url: str, secret: str, events: list[str]) -> dict:
        with self.engine.begin() as c:
            wid = c.execute(
                s.webhooks.insert()
                .values(url=url, secret=secret, events=canonical_json(events), created_at=time.time())
                .returning(s.webhooks.c.id)
            ).scalar_one()
        return self._one(select(s.webhooks).where(s.webhooks.c.id == wid))

    def list_webhooks(self, cursor: str | None = None, limit: int = 100) -> Page:
        return self._page(select(s.webhooks), [s.webhooks.c.id], ["id"], cursor, limit)

    def delete_webhook(self, wid: int) -> bool:
        with self.engine.begin() as c:
            return c.execute(s.webhooks.delete().where(s.webhooks.c.id == wid)).rowcount > 0

    def enqueue_deliveries(self, event_type: str, body: str) -> int:
        now = time.time()
        with self.engine.begin() as c:
            hooks = [_row(r) for r in c.execute(select(s.webhooks))]
            rows = [
                {"webhook_id": h["id"], "body": body, "attempts": 0, "next_at": now}
                for h in hooks
                if event_type in h["events"] or "*" in h["events"]
            ]
            if rows:
                c.execute(s.webhook_deliveries.insert(), rows)
        return len(rows)

    def due_deliveries(self, now: float, limit: int = 100) -> list[dict]:
        with self.engine.connect() as c:
            return [
                _row(r)
                for r in c.execute(
                    select(s.webhook_deliveries, s.webhooks.c.url, s.webhooks.c.secret)
                    .join(s.webhooks, s.webhooks.c.id == s.webhook_deliveries.c.webhook_id)
                    .where(s.webhook_deliveries.c.delivered_at.is_(None) & (s.webhook_deliveries.c.next_at <= now))
                    .order_by(s.webhook_deliveries.c.id)
                    .limit(limit)
                )
            ]

    def mark_delivery(self, did: int, *, delivered: bool, status: str, next_at: float | None) -> None:
        values: dict[str, Any] = {"attempts": s.webhook_deliveries.c.attempts + 1, "last_status": status[:200]}
        if delivered:
            values["delivered_at"] = time.time()
        elif next_at is not None:
            values["next_at"] = next_at
        with self.engine.begin() as c:
            c.execute(update(s.webhook_deliveries).where(s.webhook_deliveries.c.id == did).values(**values))

    # -- audit ---------------------------------------------------------------------------------
    def append_audit(self, actor: str, action: str, patient_id: str | None, detail: dict) -> None:
        """Append one entry; `hash` chains it to the previous one (see `audit_hash`)."""
        with self._audit_lock, self.engine.begin() as c:
            self._lock_audit_chain(c)
            prev = c.execute(select(s.audit.c.hash).order_by(s.audit.c.id.desc()).limit(1)).scalar()
            entry = {
                "at": time.time(),
                "actor": actor,
                "action": action,
                "patient_id": patient_id,
                "detail": canonical_json(detail),
            }
            prev = prev or "0" * 64
            c.execute(s.audit.insert().values(**entry, prev_hash=prev, hash=audit_hash(prev, entry)))

    def _lock_audit_chain(self, conn) -> None:
        """Hold the chain's tail for this transaction against other processes (the thread lock
        covers this process; one SQLite file has one writer). PostgreSQL overrides it."""

    def list_audit(self, patient_id=None, actor=None, since=None, until=None, cursor=None, limit=100) -> Page:
        stmt = select(s.audit)
        if patient_id:
            stmt = stmt.where(s.audit.c.patient_id == patient_id)
        if actor:
            stmt = stmt.where(s.audit.c.actor == actor)
        stmt = _time_range(stmt, s.audit.c.at, since, until)
        return self._page(stmt, [s.audit.c.id], ["id"], cursor, limit)

    def verify_audit(self) -> dict:
        prev = "0" * 64
        n = 0
        with self.engine.connect() as c:
            for r in c.execute(select(s.audit).order_by(s.audit.c.id)):
                d = dict(r._mapping)
                entry = {k: d[k] for k in ("at", "actor", "action", "patient_id", "detail")}
                if d["prev_hash"] != prev or d["hash"] != audit_hash(prev, entry):
                    return {"ok": False, "entries": n, "first_bad_id": int(d["id"])}
                prev = d["hash"]
                n += 1
        return {"ok": True, "entries": n, "first_bad_id": None}
