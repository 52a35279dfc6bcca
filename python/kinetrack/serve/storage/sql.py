"""`Storage`: every read and write of the service's database, as SQLAlchemy Core statements.

Rows go in and come out as plain dicts (JSON columns decoded). Writes that must be atomic
(a batch of chunk index rows with their streams' acknowledgement state; a chunk's analysis
outputs with the session checkpoint that covers them) are one method, one transaction.
Alerts are inserted with their idempotency key (patient, rule, event time): a re-raised alert is
ignored, and the method returns only the rows that were new."""

from __future__ import annotations

import hashlib
import json
import threading
import time
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Engine, bindparam, create_engine, event, func, or_, select, update
from sqlalchemy.dialects import postgresql, sqlite

from . import paging
from . import schema as s
from .migrations import migrate

JSON_COLUMNS = {"data", "detail", "heartbeat", "events"}


@dataclass
class Page:
    items: list[dict]
    next_cursor: str | None


def canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_default, allow_nan=False)


def _default(o: Any):
    if hasattr(o, "tolist"):
        return o.tolist()
    if hasattr(o, "item"):
        return o.item()
    raise TypeError(f"not JSON: {type(o).__name__}")


def _row(r) -> dict:
    d = dict(r._mapping)
    for k in JSON_COLUMNS & d.keys():
        if isinstance(d[k], str):
            d[k] = json.loads(d[k])
    return d


def open_storage(url: str, **engine_kw: Any) -> Storage:
    """A migrated Storage at `url` (sqlite:///path.db or postgresql+psycopg://…)."""
    if url.startswith("sqlite"):
        engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": 30}, **engine_kw)

        @event.listens_for(engine, "connect")
        def _pragmas(dbapi_conn, _record) -> None:
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA journal_mode=WAL")
            # Durability of acknowledged chunks rests on the fsynced raw log (rawlog.py); the
            # index is rebuilt from the log's tail after a crash, so NORMAL is enough here.
            cur.execute("PRAGMA synchronous=NORMAL")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA busy_timeout=30000")
            cur.close()
    elif url.startswith(("postgresql", "postgres://")):
        from ..storage_pg import open_pg_storage  # PgStorage: several processes may share it

        return open_pg_storage(url, **engine_kw)
    else:
        engine = create_engine(url, pool_pre_ping=True, **engine_kw)
    migrate(engine)
    return Storage(engine)


class Storage:
    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self.dialect = engine.dialect.name
        self._audit_lock = threading.Lock()
        self._stmts: dict = {}  # statements of the hot paths, built once

    # -- helpers -------------------------------------------------------------------------------
    def _insert(self, table, ignore_on: list[str] | None = None, update_cols: list[str] | None = None):
        """INSERT … ON CONFLICT (ignore_on) DO NOTHING / DO UPDATE SET update_cols; built once per
        shape (a statement object keeps its cache key, so the hot paths do not recompute it)."""
        key = (table.name, tuple(ignore_on or ()), ignore_on is None, tuple(update_cols or ()))
        got = self._stmts.get(key)
        if got is None:
            got = self._stmts[key] = self._build_insert(table, ignore_on, update_cols)
        return got

    def _insert_alert_returning(self):
        got = self._stmts.get("alert-returning")
        if got is None:
            got = self._stmts["alert-returning"] = self._insert(
                s.alerts, ["patient_id", "rule", "event_time"]
            ).returning(s.alerts.c.id)
        return got

    def _build_insert(self, table, ignore_on: list[str] | None, update_cols: list[str] | None):
        ins = (postgresql if self.dialect == "postgresql" else sqlite).insert(table)
        if ignore_on is None:
            return ins
        if update_cols:
            return ins.on_conflict_do_update(
                index_elements=ignore_on, set_={c: getattr(ins.excluded, c) for c in update_cols}
            )
        return ins.on_conflict_do_nothing(index_elements=ignore_on)

    def _page(self, stmt, cols: list, keys: list[str], cursor: str | None, limit: int) -> Page:
        limit = max(1, min(int(limit), paging.MAX_LIMIT))
        with self.engine.connect() as c:
            rows = [_row(r) for r in c.execute(paging.apply(stmt, cols, cursor, limit))]
        items, nxt = paging.split(rows, keys, limit)
        return Page(items, nxt)

    def _one(self, stmt) -> dict | None:
        with self.engine.connect() as c:
            r = c.execute(stmt).first()
        return None if r is None else _row(r)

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

    # -- devices and streams -------------------------------------------------------------------
    def create_device(self, did: str, pid: str, label: str, token_hash: str | None) -> dict:
        with self.engine.begin() as c:
            c.execute(
                s.devices.insert().values(
                    id=did,
                    patient_id=pid,
                    label=label,
                    token_hash=token_hash,
                    revoked=False,
                    created_at=time.time(),
                    heartbeat="{}",
                )
            )
        return self.get_device(did)

    def get_device(self, did: str) -> dict | None:
        return self._one(select(s.devices).where(s.devices.c.id == did))

    def device_by_token(self, token_hash: str) -> dict | None:
        return self._one(select(s.devices).where(s.devices.c.token_hash == token_hash))

    def list_devices(self, pid: str | None = None, cursor: str | None = None, limit: int = 100) -> Page:
        stmt = select(s.devices)
        if pid is not None:
            stmt = stmt.where(s.devices.c.patient_id == pid)
        return self._page(stmt, [s.devices.c.id], ["id"], cursor, limit)

    def set_device_token(self, did: str, token_hash: str | None) -> None:
        with self.engine.begin() as c:
            c.execute(
                update(s.devices).where(s.devices.c.id == did).values(token_hash=token_hash, revoked=token_hash is None)
            )

    def heartbeat(self, did: str, at: float, info: dict) -> None:
        with self.engine.begin() as c:
            c.execute(
                update(s.devices)
                .where(s.devices.c.id == did)
                .values(last_heartbeat_at=at, last_seen_at=at, heartbeat=canonical_json(info))
            )

    def upsert_stream(
        self, did: str, stream: str, pid: str, start_utc: float | None, profile: str, placement: str
    ) -> dict:
        with self.engine.begin() as c:
            c.execute(
                self._insert(s.streams, ["device_id", "stream"]).values(
                    device_id=did,
                    stream=stream,
                    patient_id=pid,
                    start_utc=start_utc,
                    profile=profile,
                    placement=placement,
                    ack_seq=-1,
                    next_offset=0,
                    max_seq=-1,
                    created_at=time.time(),
                )
            )
        return self.get_stream(did, stream)

    def get_stream(self, did: str, stream: str) -> dict | None:
        return self._one(select(s.streams).where((s.streams.c.device_id == did) & (s.streams.c.stream == stream)))

    def list_streams(self, did: str | None = None, pid: str | None = None) -> list[dict]:
        stmt = select(s.streams)
        if did is not None:
            stmt = stmt.where(s.streams.c.device_id == did)
        if pid is not None:
            stmt = stmt.where(s.streams.c.patient_id == pid)
        with self.engine.connect() as c:
            return [_row(r) for r in c.execute(stmt.order_by(s.streams.c.created_at))]

    # -- chunks --------------------------------------------------------------------------------
    def commit_chunks(
        self, rows: list[dict], stream_updates: list[dict], new_gaps: list[dict], filled: list[dict]
    ) -> None:
        """One transaction: chunk index rows, each touched stream's ack state, gaps opened/filled."""
        with self.engine.begin() as c:
            if rows:
                c.execute(self._insert(s.chunks, ["device_id", "stream", "seq"]), rows)
            if stream_updates:
                # One executemany per table for the whole batch (not two statements per stream).
                c.execute(
                    update(s.streams)
                    .where(
                        (s.streams.c.device_id == bindparam("b_did")) & (s.streams.c.stream == bindparam("b_stream"))
                    )
                    .values(
                        ack_seq=bindparam("b_ack"),
                        next_offset=bindparam("b_next"),
                        max_seq=bindparam("b_max"),
                        last_chunk_at=bindparam("b_at"),
                    ),
                    [
                        {
                            "b_did": u["device_id"],
                            "b_stream": u["stream"],
                            "b_ack": u["ack_seq"],
                            "b_next": u["next_offset"],
                            "b_max": u["max_seq"],
                            "b_at": u["at"],
                        }
                        for u in stream_updates
                    ],
                )
                seen = {u["device_id"]: u["at"] for u in stream_updates}
                c.execute(
                    update(s.devices)
                    .where(s.devices.c.id == bindparam("b_did"))
                    .values(last_seen_at=bindparam("b_at")),
                    [{"b_did": k, "b_at": v} for k, v in seen.items()],
                )
            if new_gaps:
                c.execute(s.gaps.insert(), new_gaps)
            if filled:
                c.execute(
                    update(s.gaps)
                    .where(
                        (s.gaps.c.device_id == bindparam("b_did"))
                        & (s.gaps.c.stream == bindparam("b_stream"))
                        & (s.gaps.c.to_seq <= bindparam("b_ack"))
                        & s.gaps.c.filled_at.is_(None)
                    )
                    .values(filled_at=bindparam("b_at")),
                    [
                        {"b_did": g["device_id"], "b_stream": g["stream"], "b_ack": g["ack_seq"], "b_at": g["at"]}
                        for g in filled
                    ],
                )

    def get_chunk(self, did: str, stream: str, seq: int) -> dict | None:
        return self._one(
            select(s.chunks).where(
                (s.chunks.c.device_id == did) & (s.chunks.c.stream == stream) & (s.chunks.c.seq == seq)
            )
        )

    def chunks_between(self, did: str, stream: str, first: int, last: int) -> list[dict]:
        with self.engine.connect() as c:
            return [
                _row(r)
                for r in c.execute(
                    select(s.chunks)
                    .where(
                        (s.chunks.c.device_id == did)
                        & (s.chunks.c.stream == stream)
                        & (s.chunks.c.seq >= first)
                        & (s.chunks.c.seq <= last)
                    )
                    .order_by(s.chunks.c.seq)
                )
            ]

    def last_chunk_position(self) -> tuple[int, int] | None:
        """(segment, position) of the newest indexed chunk: where log recovery starts."""
        with self.engine.connect() as c:
            r = c.execute(
                select(s.chunks.c.segment, s.chunks.c.position)
                .order_by(s.chunks.c.segment.desc(), s.chunks.c.position.desc())
                .limit(1)
            ).first()
        return None if r is None else (int(r[0]), int(r[1]))

    def open_gaps_all(self) -> list[dict]:
        with self.engine.connect() as c:
            return [_row(r) for r in c.execute(select(s.gaps).where(s.gaps.c.filled_at.is_(None)))]

    def open_gaps(self, did: str, stream: str) -> list[tuple[int, int]]:
        with self.engine.connect() as c:
            return [
                (int(a), int(b))
                for a, b in c.execute(
                    select(s.gaps.c.from_seq, s.gaps.c.to_seq)
                    .where((s.gaps.c.device_id == did) & (s.gaps.c.stream == stream) & s.gaps.c.filled_at.is_(None))
                    .order_by(s.gaps.c.from_seq)
                )
            ]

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


def audit_hash(prev_hash: str, entry: dict) -> str:
    return hashlib.sha256((prev_hash + canonical_json(entry)).encode()).hexdigest()


def _time_range(stmt, col, since: float | None, until: float | None):
    if since is not None:
        stmt = stmt.where(col >= since)
    if until is not None:
        stmt = stmt.where(col < until)
    return stmt
