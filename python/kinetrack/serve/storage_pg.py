"""The PostgreSQL backend of the service's storage: the same `Storage` statements (SQLAlchemy 2
Core through psycopg 3; `storage/sql.py` renders its upserts for either dialect), plus what only
matters when several processes share one database — the scale-out roles (ingest, workers, api)
on one or many machines:

* the audit log's hash chain is extended under a transaction-scoped advisory lock, so two
  processes appending at once cannot both chain onto the same previous entry (SQLite serialises
  writers by itself; a thread lock only serialises one process);
* the pool is sized for a worker's threads, and connections are not pinged before each use
  (`pool_pre_ping` cost a database round trip per transaction — a quarter of a worker's
  samples in a profile): after the server restarts, the first statement on a dead connection
  fails — a worker replays that patient, ingest answers 503 and the gateway re-sends — and
  SQLAlchemy then replaces the pool's connections; connections are also renewed every
  `POOL_RECYCLE_S`.

`kinetrack serve --database postgresql://…` selects it (a bare `postgresql://` URL is given the
psycopg 3 driver). Migrations are the shared versioned ones (`storage/migrations.py`)."""

from __future__ import annotations

from sqlalchemy import create_engine, text

from ..errors import KinetrackError
from .storage import schema as s
from .storage.migrations import migrate
from .storage.sql import Storage

AUDIT_LOCK_KEY = 0x6B74_6175  # "ktau": the advisory lock id serialising audit appends
MIGRATE_LOCK_KEY = 0x6B74_6D67  # "ktmg": held while one process migrates
POOL_RECYCLE_S = 600  # a pooled connection older than this is replaced at checkout


def normalise_url(url: str) -> str:
    """postgresql:// and postgres:// → postgresql+psycopg:// (psycopg 3); others unchanged."""
    for prefix in ("postgresql://", "postgres://"):
        if url.startswith(prefix):
            return "postgresql+psycopg://" + url[len(prefix) :]
    return url


def is_postgres(url: str) -> bool:
    return url.startswith(("postgresql", "postgres://"))


def _int_max(column) -> int:
    """The largest value a PostgreSQL integer column holds (int4 or int8)."""
    from sqlalchemy import BigInteger

    return (1 << 63) - 1 if isinstance(column.type, BigInteger) else (1 << 31) - 1


class PgStorage(Storage):
    """`Storage` on PostgreSQL, safe for several processes at once."""

    def chunks_between(self, did: str, stream: str, first: int, last: int) -> list[dict]:
        # PostgreSQL refuses a bound outside the column's type (SQLite compares any integer).
        return super().chunks_between(did, stream, first, min(int(last), _int_max(s.chunks.c.seq)))

    def _lock_audit_chain(self, conn) -> None:
        # Several processes append to one chain: without this they fork it (two entries on one tail).
        conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": AUDIT_LOCK_KEY})


def open_pg_storage(url: str, pool_size: int = 8, **engine_kw) -> PgStorage:
    """A migrated `PgStorage` at a postgresql URL; a server that cannot be reached is a clear error."""
    import sqlalchemy.exc

    url = normalise_url(url)
    try:
        engine = create_engine(
            url, pool_size=pool_size, max_overflow=pool_size, pool_recycle=POOL_RECYCLE_S, **engine_kw
        )
        # Several roles may start at once: one migrates, the others wait and find it done.
        with engine.connect() as lock:
            lock.execute(text("SELECT pg_advisory_lock(:k)"), {"k": MIGRATE_LOCK_KEY})
            try:
                migrate(engine)
            finally:
                lock.execute(text("SELECT pg_advisory_unlock(:k)"), {"k": MIGRATE_LOCK_KEY})
    except sqlalchemy.exc.OperationalError as exc:
        raise KinetrackError(f"cannot open PostgreSQL database: {str(exc.orig).strip().splitlines()[0]}") from None
    except ModuleNotFoundError as exc:
        raise KinetrackError(f"PostgreSQL driver missing ({exc.name}): pip install 'psycopg[binary]'") from None
    return PgStorage(engine)
