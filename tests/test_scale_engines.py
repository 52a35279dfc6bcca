"""The engine harness itself: the PostgreSQL cluster and the JetStream server the scale-out tests
start are real, reachable on 127.0.0.1, and isolated per database / per test."""

from __future__ import annotations

import asyncio

import pytest


def test_postgres_fresh_database_roundtrip(postgres_url, postgres_server):
    sa = pytest.importorskip("sqlalchemy")
    assert "127.0.0.1" in postgres_url
    eng = sa.create_engine(postgres_url)
    try:
        with eng.begin() as c:
            c.execute(sa.text("CREATE TABLE t (k text PRIMARY KEY, v int)"))
            c.execute(sa.text("INSERT INTO t VALUES ('a', 1)"))
        with eng.connect() as c:
            assert c.execute(sa.text("SELECT v FROM t")).scalar() == 1
            assert c.execute(sa.text("SHOW server_version_num")).scalar() >= "120000"
    finally:
        eng.dispose()
    # Another fresh database does not see the first one's table.
    other = sa.create_engine(postgres_server.create_database())
    try:
        with other.connect() as c:
            assert c.execute(sa.text("SELECT to_regclass('t')")).scalar() is None
    finally:
        other.dispose()


def test_nats_jetstream_stores_and_survives_restart(nats_server):
    nats = pytest.importorskip("nats", reason="nats-py not installed")

    async def publish() -> int:
        nc = await nats.connect(nats_server.url)
        js = nc.jetstream()
        await js.add_stream(name="SMOKE", subjects=["smoke.>"])
        ack = await js.publish("smoke.a", b"payload")
        await nc.close()
        return ack.seq

    async def read() -> bytes:
        nc = await nats.connect(nats_server.url)
        js = nc.jetstream()
        msg = await js.get_msg("SMOKE", 1)
        await nc.close()
        return msg.data

    assert asyncio.run(publish()) == 1
    nats_server.kill()  # kill -9: what JetStream acknowledged is on disk
    nats_server.start()
    assert asyncio.run(read()) == b"payload"
