"""Versioned migrations. Each entry is (version, name, apply(connection)); `migrate` applies the
ones newer than the database's `schema_version`, each in its own transaction, in order. Version 1
creates the tables of `schema.py` through SQLAlchemy DDL (so it renders for SQLite and PostgreSQL
alike) and makes the audit log append-only with triggers; later versions append plain SQL or DDL
here — a released version is never edited."""

from __future__ import annotations

import time
from collections.abc import Callable

from sqlalchemy import Connection, Engine, inspect, select, text

from . import schema

_AUDIT_TRIGGERS = {
    "sqlite": [
        "CREATE TRIGGER audit_no_update BEFORE UPDATE ON audit BEGIN SELECT RAISE(ABORT, 'audit is append-only'); END",
        "CREATE TRIGGER audit_no_delete BEFORE DELETE ON audit BEGIN SELECT RAISE(ABORT, 'audit is append-only'); END",
    ],
    "postgresql": [
        "CREATE FUNCTION audit_append_only() RETURNS trigger AS $$ BEGIN RAISE EXCEPTION 'audit is append-only'; END $$ LANGUAGE plpgsql",
        "CREATE TRIGGER audit_no_change BEFORE UPDATE OR DELETE ON audit FOR EACH ROW EXECUTE FUNCTION audit_append_only()",
    ],
}


def _v1(conn: Connection) -> None:
    tables = [t for t in schema.metadata.sorted_tables if t.name != "schema_version"]
    schema.metadata.create_all(conn, tables=tables)
    for stmt in _AUDIT_TRIGGERS.get(conn.dialect.name, []):
        conn.execute(text(stmt))


MIGRATIONS: list[tuple[int, str, Callable[[Connection], None]]] = [
    (1, "initial schema: users, patients, devices, streams, chunks, derived data, alerts, audit", _v1),
]


def current_version(engine: Engine) -> int:
    if not inspect(engine).has_table("schema_version"):
        return 0
    with engine.connect() as conn:
        v = conn.execute(
            select(schema.schema_version.c.version).order_by(schema.schema_version.c.version.desc())
        ).first()
    return 0 if v is None else int(v[0])


def migrate(engine: Engine) -> int:
    """Bring the database to the newest version; returns it."""
    schema.schema_version.create(engine, checkfirst=True)
    have = current_version(engine)
    for version, name, apply in MIGRATIONS:
        if version <= have:
            continue
        with engine.begin() as conn:
            apply(conn)
            conn.execute(schema.schema_version.insert().values(version=version, name=name, applied_at=time.time()))
        have = version
    return have
