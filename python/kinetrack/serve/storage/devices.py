"""`Storage`'s devices, their streams, the chunk index and the gaps in it (the ingest side)."""

from __future__ import annotations

import time

from sqlalchemy import bindparam, select, update

from . import schema as s
from .base import Page, StorageBase, _row, canonical_json


class DeviceQueries(StorageBase):
    """Devices, streams, chunk index rows and gaps."""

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
