"""What the typed wrappers of the core's wire decoders (`kinetrack.wire`, `kinetrack.wire_imu`)
share: decoded frames as a frozen dataclass of numpy columns (one row per frame), counters as a
frozen dataclass of ints, and the streaming decoder that wraps a core decoder and types what it
returns. The decoding itself runs in `kinetrack._core`."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np


class FrameColumns:
    """Base of a frozen dataclass of (N, ...) numpy columns, one row per frame; a subclass
    defines `empty()`."""

    @classmethod
    def from_dict(cls, d: dict[str, Any]):
        return cls(**{f.name: d[f.name] for f in fields(cls)})

    @classmethod
    def empty(cls):
        raise NotImplementedError

    @classmethod
    def concat(cls, parts: list):
        """Frames of consecutive feeds joined in order."""
        if not parts:
            return cls.empty()
        return cls(**{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(cls)})

    def rows(self, keep):
        """The frames selected by a boolean mask or an index array."""
        return type(self)(**{f.name: getattr(self, f.name)[keep] for f in fields(self)})

    def __len__(self) -> int:
        return int(getattr(self, fields(self)[0].name).shape[0])


class Counters:
    """Base of a frozen dataclass of a decode's integer counters."""

    @classmethod
    def from_dict(cls, d: dict[str, int]):
        return cls(**{f.name: int(d[f.name]) for f in fields(cls)})

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class TypedDecoder:
    """A core streaming decoder whose frames and counters come back typed (`frames_type`,
    `stats_type`): `feed` chunks of any size, then `finish`; chunked feeding gives exactly the
    frames and counters of one decode over the whole stream."""

    frames_type: type[FrameColumns]
    stats_type: type[Counters]

    def __init__(self, inner: Any) -> None:
        self._inner = inner

    def feed(self, data: bytes | bytearray | memoryview):
        return self.frames_type.from_dict(self._inner.feed(data))

    def finish(self):
        """End of stream: decide the pending bytes; what cannot make a frame is truncated."""
        return self.frames_type.from_dict(self._inner.finish())

    def stats(self):
        return self.stats_type.from_dict(self._inner.stats())

    def get_state(self) -> dict[str, Any]:
        """The running state as a JSON-serialisable dict."""
        return self._inner.get_state()

    def set_state(self, state: dict[str, Any]) -> None:
        """Resume from `get_state()`; an inconsistent state raises CoreError."""
        self._inner.set_state(state)

    def __repr__(self) -> str:
        return repr(self._inner)
