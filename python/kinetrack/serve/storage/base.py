"""What every part of `Storage` shares: row decoding (JSON columns), canonical JSON, the audit
hash, time-range filters, and `StorageBase` — the engine plus the statement helpers (dialect
insert-or-ignore / upsert built once per shape, keyset pages, single rows)."""

from __future__ import annotations

import hashlib
import json
import threading
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Engine
from sqlalchemy.dialects import postgresql, sqlite

from . import paging
from . import schema as s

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


def audit_hash(prev_hash: str, entry: dict) -> str:
    return hashlib.sha256((prev_hash + canonical_json(entry)).encode()).hexdigest()


def _time_range(stmt, col, since: float | None, until: float | None):
    if since is not None:
        stmt = stmt.where(col >= since)
    if until is not None:
        stmt = stmt.where(col < until)
    return stmt


class StorageBase:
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
