"""The hand-off from ingest to analysis: `Bus.publish(ChunkReady)` after a chunk is durable,
`Bus.consume(callback)` by the analysis side. In one process it is a direct call
(`InProcessBus`); the scale-out roles put a durable log (NATS JetStream) behind the same two
methods. A consumer must tolerate repeats and out-of-order delivery: it analyses by `seq` and
re-reads anything missing from storage."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class ChunkReady:
    device_id: str
    stream: str
    patient_id: str
    seq: int
    ack_seq: int  # the stream's highest contiguous seq after this chunk
    data: bytes | None  # the chunk's bytes (None: read them from the raw log)
    arrived_monotonic: float  # when its request arrived (time.monotonic of this host)


class ChunkNotDelivered(LookupError):
    """A chunk the analysis needs is not here yet: the bus delivers (or redelivers) it later.
    Analysis of that stream waits for it instead of failing and dropping what it holds."""


class Bus(Protocol):
    def publish(self, msg: ChunkReady) -> None: ...

    def consume(self, callback: Callable[[ChunkReady], None]) -> None: ...


class InProcessBus:
    def __init__(self) -> None:
        self._consumers: list[Callable[[ChunkReady], None]] = []

    def publish(self, msg: ChunkReady) -> None:
        for c in self._consumers:
            c(msg)

    def consume(self, callback: Callable[[ChunkReady], None]) -> None:
        self._consumers.append(callback)
