"""`Storage`: every read and write of the service's database, as SQLAlchemy Core statements.

Rows go in and come out as plain dicts (JSON columns decoded). Writes that must be atomic
(a batch of chunk index rows with their streams' acknowledgement state; a chunk's analysis
outputs with the session checkpoint that covers them) are one method, one transaction.
Alerts are inserted with their idempotency key (patient, rule, event time): a re-raised alert is
ignored, and the method returns only the rows that were new.

The methods live by job in sibling modules (`people`, `devices`, `outputs`, `notify`, helpers in
`base`); `Storage` combines them."""

from __future__ import annotations

from typing import Any

from sqlalchemy import create_engine, event

from .devices import DeviceQueries
from .migrations import migrate
from .notify import NotifyQueries
from .outputs import OutputQueries
from .people import PeopleQueries

__all__ = ["Storage", "open_storage"]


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


class Storage(PeopleQueries, DeviceQueries, OutputQueries, NotifyQueries):
    """Every read and write of the service's database (one engine; see the module docstring)."""
