"""`Storage`'s analysis outputs (epochs, events, days, completeness) with the session checkpoint
that covers them, and alerts (idempotent insert, history, escalation, per-patient counts)."""

from __future__ import annotations

import json
import time
from typing import Any

from sqlalchemy import func, or_, select, update

from . import schema as s
from .base import Page, StorageBase, _row, _time_range


class OutputQueries(StorageBase):
    """Analysis outputs, checkpoints and alerts."""

    # -- analysis outputs and checkpoints ------------------------------------------------------
    def store_outputs(
        self,
        *,
        epochs: list[dict],
        events: list[dict],
        days: list[dict],
        completeness: list[dict],
        alerts: list[dict],
        checkpoint: dict | None,
    ) -> list[dict]:
        """One transaction: derived rows (upserted by their keys), alerts (insert-or-ignore by
        the idempotency key) and, when given, the session checkpoint covering them. Returns the
        alerts that were new."""
        new: list[dict] = []
        with self.engine.begin() as c:
            if epochs:
                c.execute(self._insert(s.epochs, ["patient_id", "kind", "time_utc"], ["data", "epoch_s"]), epochs)
            if events:
                c.execute(self._insert(s.events, ["patient_id", "kind", "time_utc"]), events)
            if days:
                c.execute(self._insert(s.days, ["patient_id", "day"], ["data", "updated_at"]), days)
            if completeness:
                # Absolute per-day figures from the session worker's checkpointed counters, so a
                # replay after a restart rewrites the same value instead of adding twice.
                c.execute(self._insert(s.completeness, ["patient_id", "day"], ["received_s"]), completeness)
            for a in alerts:
                res = c.execute(self._insert_alert_returning(), a)
                got = res.first()
                if got is not None:
                    new.append({**a, "id": int(got[0])})
                    c.execute(
                        s.alert_history.insert().values(
                            alert_id=int(got[0]), at=a["raised_at"], by="system", action="raised", note=""
                        )
                    )
            if checkpoint is not None:
                c.execute(
                    self._insert(s.checkpoints, ["device_id", "stream"], ["seq", "state", "updated_at"]), checkpoint
                )
        for a in new:
            if isinstance(a.get("data"), str):
                a["data"] = json.loads(a["data"])
        return new

    def load_checkpoint(self, did: str, stream: str) -> dict | None:
        return self._one(
            select(s.checkpoints).where((s.checkpoints.c.device_id == did) & (s.checkpoints.c.stream == stream))
        )

    def list_epochs(self, pid: str, kind: str | None, since: float | None, until: float | None, cursor, limit) -> Page:
        stmt = select(s.epochs).where(s.epochs.c.patient_id == pid)
        if kind:
            stmt = stmt.where(s.epochs.c.kind == kind)
        stmt = _time_range(stmt, s.epochs.c.time_utc, since, until)
        return self._page(stmt, [s.epochs.c.time_utc, s.epochs.c.kind], ["time_utc", "kind"], cursor, limit)

    def list_events(self, pid: str, since: float | None, until: float | None, cursor, limit) -> Page:
        stmt = _time_range(select(s.events).where(s.events.c.patient_id == pid), s.events.c.time_utc, since, until)
        return self._page(stmt, [s.events.c.time_utc, s.events.c.id], ["time_utc", "id"], cursor, limit)

    def list_days(self, pid: str, day_from: str | None, day_to: str | None, cursor, limit) -> Page:
        stmt = select(s.days).where(s.days.c.patient_id == pid)
        if day_from:
            stmt = stmt.where(s.days.c.day >= day_from)
        if day_to:
            stmt = stmt.where(s.days.c.day <= day_to)
        return self._page(stmt, [s.days.c.day], ["day"], cursor, limit)

    def list_completeness(self, pid: str, cursor, limit) -> Page:
        stmt = select(s.completeness).where(s.completeness.c.patient_id == pid)
        return self._page(stmt, [s.completeness.c.day], ["day"], cursor, limit)

    # -- alerts --------------------------------------------------------------------------------
    def get_alert(self, aid: int) -> dict | None:
        a = self._one(select(s.alerts).where(s.alerts.c.id == aid))
        if a is not None:
            with self.engine.connect() as c:
                a["history"] = [
                    _row(r)
                    for r in c.execute(
                        select(s.alert_history).where(s.alert_history.c.alert_id == aid).order_by(s.alert_history.c.id)
                    )
                ]
        return a

    def list_alerts(
        self,
        patient_ids: list[str] | None,
        state: str | None = None,
        severity: str | None = None,
        since: float | None = None,
        until: float | None = None,
        cursor: str | None = None,
        limit: int = 100,
    ) -> Page:
        stmt = select(s.alerts)
        if patient_ids is not None:
            stmt = stmt.where(s.alerts.c.patient_id.in_(patient_ids))
        if state:
            stmt = stmt.where(s.alerts.c.state == state)
        if severity:
            stmt = stmt.where(s.alerts.c.severity == severity)
        stmt = _time_range(stmt, s.alerts.c.event_time, since, until)
        return self._page(stmt, [s.alerts.c.event_time, s.alerts.c.id], ["event_time", "id"], cursor, limit)

    def open_alert_counts(self, pid: str) -> dict[str, int]:
        return self.patient_activity([pid])[pid]["open_alerts"]

    def patient_activity(self, pids: list[str]) -> dict[str, dict]:
        """Per patient: the last chunk's arrival over its streams (`last_chunk_at`, None if never)
        and its open (unresolved) alerts by severity — two grouped queries for a whole page of
        patients, not two per patient."""
        out = {p: {"last_chunk_at": None, "open_alerts": {"urgent": 0, "warning": 0, "info": 0}} for p in pids}
        with self.engine.connect() as c:
            for k in range(0, len(pids), 500):  # bound the IN list (SQLite's variable limit)
                part = pids[k : k + 500]
                for pid, last in c.execute(
                    select(s.streams.c.patient_id, func.max(s.streams.c.last_chunk_at))
                    .where(s.streams.c.patient_id.in_(part))
                    .group_by(s.streams.c.patient_id)
                ):
                    out[pid]["last_chunk_at"] = last
                for pid, sev, n in c.execute(
                    select(s.alerts.c.patient_id, s.alerts.c.severity, func.count())
                    .where(s.alerts.c.patient_id.in_(part) & (s.alerts.c.state != "resolved"))
                    .group_by(s.alerts.c.patient_id, s.alerts.c.severity)
                ):
                    if sev in out[pid]["open_alerts"]:
                        out[pid]["open_alerts"][sev] = int(n)
        return out

    def change_alert(self, aid: int, by: str, action: str, note: str, **values: Any) -> dict | None:
        with self.engine.begin() as c:
            if values:
                c.execute(update(s.alerts).where(s.alerts.c.id == aid).values(**values))
            c.execute(s.alert_history.insert().values(alert_id=aid, at=time.time(), by=by, action=action, note=note))
        return self.get_alert(aid)

    def due_escalations(self, now: float, after_s: float) -> list[dict]:
        with self.engine.connect() as c:
            return [
                _row(r)
                for r in c.execute(
                    select(s.alerts).where(
                        (s.alerts.c.severity == "urgent")
                        & (s.alerts.c.state == "new")
                        & s.alerts.c.escalated_at.is_(None)
                        & (s.alerts.c.raised_at <= now - after_s)
                        & or_(s.alerts.c.snoozed_until.is_(None), s.alerts.c.snoozed_until <= now)
                    )
                )
            ]
