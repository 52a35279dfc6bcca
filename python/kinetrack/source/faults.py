"""Seeded fault injection for the emulator: what a real UART link does to a byte stream.

A fault spec is a comma-separated list of `key=value` items (keys may repeat where noted):

- `drop=P`      each packet, with probability P, loses a run of 1..8 consecutive bytes;
- `flip=P`      each packet, with probability P, has one random bit inverted;
- `overrun=B`   the host receive buffer holds B bytes; bytes arriving while it is full are lost
                (a pty would buffer them, a UART drops them); default 4095, the tty line buffer;
- `disconnect=T+D`  at T seconds of device time the port disappears for D seconds (unplug /
                replug); repeatable;
- `seed=N`      seed of the fault generator (default: the simulator seed).

Every injected fault is logged with its offset in the clean encoded stream, so a test can
rebuild exactly what a reader should have received.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..errors import KinetrackError

DEFAULT_RX_BUFFER_BYTES = 4095
MAX_DROP_RUN_BYTES = 8


@dataclass(frozen=True)
class Disconnect:
    at_s: float
    for_s: float


@dataclass(frozen=True)
class FaultSpec:
    drop_p: float = 0.0
    flip_p: float = 0.0
    rx_buffer_bytes: int = DEFAULT_RX_BUFFER_BYTES
    disconnects: tuple[Disconnect, ...] = ()
    seed: int | None = None

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["disconnects"] = [dataclasses.asdict(x) for x in self.disconnects]
        return d


def parse_faults(spec: str | None) -> FaultSpec:
    """Parse `drop=0.01,flip=0.01,overrun=512,disconnect=3+1.5,seed=7`; errors name the item."""
    if not spec:
        return FaultSpec()
    values: dict = {"disconnects": []}
    for item in spec.split(","):
        item = item.strip()
        if not item:
            continue
        key, sep, value = item.partition("=")
        if not sep:
            raise KinetrackError(f"fault {item!r}: expected key=value (drop, flip, overrun, disconnect, seed)")
        if key not in ("drop", "flip", "overrun", "disconnect", "seed"):
            raise KinetrackError(f"unknown fault {key!r} (known: drop, flip, overrun, disconnect, seed)")
        try:
            if key in ("drop", "flip"):
                p = float(value)
                if not 0.0 <= p <= 1.0:
                    raise ValueError
                values[f"{key}_p"] = p
            elif key == "overrun":
                n = int(value)
                if n < 1:
                    raise ValueError
                values["rx_buffer_bytes"] = n
            elif key == "disconnect":
                at, plus, dur = value.partition("+")
                d = Disconnect(float(at), float(dur))
                if not plus or d.at_s < 0 or d.for_s <= 0:
                    raise ValueError
                values["disconnects"].append(d)
            else:
                values["seed"] = int(value)
        except ValueError:
            hints = {
                "drop": "a probability 0..1",
                "flip": "a probability 0..1",
                "overrun": "a buffer size in bytes >= 1",
                "disconnect": "AT+FOR in seconds, e.g. 3+1.5",
                "seed": "an integer",
            }
            raise KinetrackError(f"fault {item!r}: value must be {hints[key]}") from None
    values["disconnects"] = tuple(sorted(values["disconnects"], key=lambda d: d.at_s))
    return FaultSpec(**values)


@dataclass
class FaultLog:
    """What was injected where; offsets are into the clean encoded stream."""

    events: list[dict] = field(default_factory=list)

    def add(self, kind: str, **fields) -> None:
        last = self.events[-1] if self.events else None
        if (
            kind == "overrun"
            and last is not None
            and last["kind"] == "overrun"
            and last["offset"] + last["length"] == fields["offset"]
        ):
            last["length"] += fields["length"]  # one stall, one event
            return
        self.events.append({"kind": kind, **fields})

    def counts(self) -> dict[str, int]:
        out = {
            "drop_events": 0,
            "dropped_bytes": 0,
            "flips": 0,
            "overrun_bytes": 0,
            "disconnects": 0,
            "disconnect_bytes": 0,
            "unread_bytes": 0,
        }
        for e in self.events:
            k = e["kind"]
            if k == "drop":
                out["drop_events"] += 1
                out["dropped_bytes"] += e["length"]
            elif k == "flip":
                out["flips"] += 1
            elif k == "overrun":
                out["overrun_bytes"] += e["length"]
            elif k == "disconnect":
                out["disconnects"] += 1
                out["disconnect_bytes"] += e["length"]
            elif k == "unread":
                out["unread_bytes"] += e["length"]
        return out


def corrupt_frame(
    frame: bytes, offset: int, index: int, spec: FaultSpec, rng: np.random.Generator, log: FaultLog
) -> tuple[bytes, np.ndarray]:
    """Apply flip then drop to one packet starting at stream `offset`.

    Returns the bytes to send and, for each of them, its offset in the clean stream (so later
    losses, such as overruns, can be logged in clean-stream coordinates too)."""
    buf = bytearray(frame)
    offsets = np.arange(offset, offset + len(buf), dtype=np.int64)
    if spec.flip_p > 0 and rng.random() < spec.flip_p:
        pos = int(rng.integers(len(buf)))
        bit = int(rng.integers(8))
        buf[pos] ^= 1 << bit
        log.add("flip", offset=offset + pos, bit=bit, frame=index)
    if spec.drop_p > 0 and rng.random() < spec.drop_p:
        length = int(rng.integers(1, MAX_DROP_RUN_BYTES + 1))
        pos = int(rng.integers(len(buf) - length + 1))
        del buf[pos : pos + length]
        offsets = np.delete(offsets, np.s_[pos : pos + length])
        log.add("drop", offset=offset + pos, length=length, frame=index)
    return bytes(buf), offsets


def runs(offsets: np.ndarray) -> list[tuple[int, int]]:
    """Split clean-stream offsets into contiguous (start, length) runs."""
    if len(offsets) == 0:
        return []
    breaks = np.flatnonzero(np.diff(offsets) != 1) + 1
    out = []
    for part in np.split(offsets, breaks):
        out.append((int(part[0]), int(len(part))))
    return out


def expected_received(clean: bytes, events: list[dict]) -> bytes:
    """The bytes a reader should receive given the clean stream and a fault log."""
    buf = np.frombuffer(clean, dtype=np.uint8).copy()
    keep = np.ones(len(buf), dtype=bool)
    for e in events:
        if e["kind"] == "flip":
            buf[e["offset"]] ^= np.uint8(1 << e["bit"])
        elif "length" in e:
            keep[e["offset"] : e["offset"] + e["length"]] = False
    return buf[keep].tobytes()
