"""The recording object every device-file reader returns: metadata plus a stream of sample
chunks in SI units on a clock whose start instant (UTC) and zone are known.

A reader supplies the file's header facts and a generator of decoded pieces (the dicts the
Rust decoders return: device-clock `time_ns`, `acc_g`, `gyr_dps`, ...); this base class turns
them into chunks of at most `max_samples` samples, converts units (g → m/s², deg/s → rad/s)
and times (device clock → seconds since the first sample), and collects the damaged units
the decoder reported (logged as warnings; reading goes on)."""

from __future__ import annotations

import itertools
import logging
import os
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ... import timebase
from ...errors import FormatError

log = logging.getLogger(__name__)

G_M_S2 = timebase.GRAVITY_M_S2
DEG_TO_RAD = np.pi / 180.0
#: Bytes read from the file per decoder call; the first read is small, so finding the first
#: sample (for `meta.start_utc`) does not decode a whole small file twice.
READ_BYTES = 1 << 20
FIRST_READ_BYTES = 1 << 14
#: Samples per chunk unless the caller asks otherwise (about ten minutes at 100 Hz).
DEFAULT_CHUNK_SAMPLES = 60_000


class DeviceChunk(NamedTuple):
    """One block of samples: `time_s` seconds since the recording's first sample (device time
    0, the instant `meta.start_utc`), `acc_m_s2` (N, 3) specific force, `gyr_rad_s` (N, 3) or
    None, `extra`: `time_ns` (device clock, ns, as written), and where the device has them
    `temperature_c`, `light`, `filled` (True = not measured, filled in over idle sleep)."""

    time_s: np.ndarray
    acc_m_s2: np.ndarray
    gyr_rad_s: np.ndarray | None
    extra: dict[str, np.ndarray]


@dataclass
class DeviceMeta:
    """What the file says about the device and the recording.

    `start_utc` is the instant of the first sample; `tz` the zone the patient's days are cut in
    (an IANA name); `zone_source` says where it came from: "device" (the file states a UTC
    offset), "argument" (the caller's `tz`), or "assumed" (neither: the device clock is taken
    as UTC and the report says so)."""

    format: str
    path: str
    device: str
    serial: str
    rate_hz: float
    range_g: float | None
    gyro_range_dps: float | None
    has_gyro: bool
    start_utc: datetime
    tz: str
    zone_source: str
    utc_offset_s: float
    device_clock_start: str
    channels: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["start_utc"] = self.start_utc.isoformat()
        return d


def resolve_zone(device_offset_s: float | None, tz: str | None) -> tuple[str, str, float | None]:
    """(zone for days, where it came from, UTC offset of the device clock or None if the
    device clock's zone must come from `tz`). The device's own offset, when it states one,
    fixes the instant; the caller's `tz` still decides where the days are cut (a fixed offset
    knows no daylight saving)."""
    if tz is not None:
        timebase.check_zone(tz)
    if device_offset_s is not None:
        zone = tz or timebase.fixed_offset_zone(device_offset_s)
        if zone is None:
            raise FormatError(
                f"the device clock is UTC{timebase.format_offset(device_offset_s)}, which no IANA zone "
                "names; give the patient's zone with --tz"
            )
        return zone, "argument" if tz else "device", device_offset_s
    if tz is not None:
        return tz, "argument", None
    return "UTC", "assumed", None


class DeviceRecording:
    """Base of the readers. Subclasses set `meta` in `__init__` (using `_first_time_ns` and
    `_make_meta`) and implement `_pieces()`, a generator of decoder dicts over the whole file."""

    meta: DeviceMeta

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.issues: list[dict[str, Any]] = []
        self._t0_ns: int = 0
        self._local_ns_to_utc: float | None = None
        self._primed: tuple[list[dict[str, Any]], Iterator[dict[str, Any]]] | None = None

    # -- to implement -------------------------------------------------------------------
    def _pieces(self) -> Iterator[dict[str, Any]]:  # pragma: no cover - abstract
        raise NotImplementedError

    # -- helpers for subclasses ----------------------------------------------------------
    def _first_time_ns(self) -> int:
        """The device time of the first sample. The pieces decoded to find it, and the decoder
        that made them, are kept for the first `iter_chunks`, which goes on from there instead
        of decoding the start of the file a second time."""
        pieces = self._pieces()
        held: list[dict[str, Any]] = []
        for piece in pieces:
            held.append(piece)
            if len(piece["time_ns"]):
                self._primed = (held, pieces)
                return int(piece["time_ns"][0])
        raise FormatError(f"{self.path.name}: no samples could be read from this file")

    def _make_meta(self, *, device_offset_s: float | None, tz: str | None, **fields: Any) -> DeviceMeta:
        zone, source, offset_s = resolve_zone(device_offset_s, tz)
        self._t0_ns = self._first_time_ns()
        self.issues.clear()
        clock_start = datetime(1970, 1, 1) + timedelta(microseconds=self._t0_ns // 1000)
        if offset_s is None:
            start = timebase.localize(clock_start, zone)
            offset_s = start.utcoffset().total_seconds()
        else:
            start = (clock_start - timedelta(seconds=offset_s)).replace(tzinfo=timezone.utc)
        if source == "assumed":
            log.warning(
                "%s: the file does not say which zone its clock is in; taken as UTC (give --tz)",
                self.path.name,
            )
        return DeviceMeta(
            path=str(self.path),
            start_utc=start.astimezone(timezone.utc),
            tz=zone,
            zone_source=source,
            utc_offset_s=float(offset_s),
            device_clock_start=clock_start.isoformat(),
            **fields,
        )

    def _note(self, issues: list[dict[str, Any]]) -> None:
        for issue in issues:
            self.issues.append(issue)
            log.warning("%s: %s", self.path.name, issue["message"])

    # -- public --------------------------------------------------------------------------
    def iter_chunks(self, max_samples: int = DEFAULT_CHUNK_SAMPLES) -> Iterator[DeviceChunk]:
        """Chunks of at most `max_samples` samples, in time order, from the start of the file
        (each decoded piece is cut, never joined: no copies). Memory stays bounded by one read
        of the file and its samples."""
        if max_samples < 1:
            raise ValueError("max_samples must be at least 1")
        self.issues.clear()
        primed, self._primed = self._primed, None
        pieces = itertools.chain(*primed) if primed else self._pieces()
        for piece in pieces:
            self._note(piece.get("issues", []))
            n = len(piece["time_ns"])
            if n == 0:
                continue
            # The piece's arrays are this reader's own (fresh from the decoder): units are
            # converted in place and chunks are views, so reading allocates only `time_s`.
            t_ns = piece["time_ns"]
            time_s = np.empty(n)
            np.subtract(t_ns, self._t0_ns, out=time_s, casting="unsafe")  # exact int64 difference
            time_s /= 1e9
            acc = _in_place_times(piece["acc_g"], G_M_S2)
            gyr = piece.get("gyr_dps")
            gyr = None if gyr is None else _in_place_times(gyr, DEG_TO_RAD)
            extra_keys = [k for k in ("temperature_c", "light", "filled") if piece.get(k) is not None]
            for a in range(0, n, max_samples):
                b = min(a + max_samples, n)
                extra = {"time_ns": t_ns[a:b]}
                for k in extra_keys:
                    extra[k] = piece[k][a:b]
                yield DeviceChunk(time_s[a:b], acc[a:b], None if gyr is None else gyr[a:b], extra)

    def read_all(self) -> DeviceChunk:
        """The whole recording as one chunk (small files, tests)."""
        parts = list(self.iter_chunks(max_samples=10_000_000))
        if not parts:
            raise FormatError(f"{self.path.name}: no samples")
        if len(parts) == 1:
            return parts[0]
        gyr = None if parts[0].gyr_rad_s is None else np.concatenate([p.gyr_rad_s for p in parts])
        extra = {k: np.concatenate([p.extra[k] for p in parts]) for k in parts[0].extra}
        return DeviceChunk(
            np.concatenate([p.time_s for p in parts]),
            np.concatenate([p.acc_m_s2 for p in parts]),
            gyr,
            extra,
        )

    # -- the same face as kinetrack.read()'s Recording ----------------------------------
    @property
    def start_time_utc(self) -> str:
        return self.meta.start_utc.isoformat()

    @property
    def placement(self) -> str | None:
        return None  # device files do not say where the device was worn

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(time_s (N,), acc_m_s2 (N, 3), gyr_rad_s (N, 3) or None) of the whole file."""
        c = self.read_all()
        return c.time_s, c.acc_m_s2, c.gyr_rad_s

    def to_pandas(self):
        """A DataFrame indexed by UTC time (tz-aware) with `time_s`, `acc_{x,y,z}_m_s2`,
        `gyr_{x,y,z}_rad_s` (if present) and the extra channels; `df.attrs["units"]` and
        `df.attrs["meta"]` as kinetrack.read()'s view. Loads the whole file."""
        import pandas as pd

        c = self.read_all()
        cols: dict[str, Any] = {"time_s": c.time_s}
        for i, a in enumerate("xyz"):
            cols[f"acc_{a}_m_s2"] = c.acc_m_s2[:, i]
        if c.gyr_rad_s is not None:
            for i, a in enumerate("xyz"):
                cols[f"gyr_{a}_rad_s"] = c.gyr_rad_s[:, i]
        for k, v in c.extra.items():
            if k != "time_ns":
                cols[k] = v
        start_ns = int(pd.Timestamp(self.meta.start_utc).value)
        index = pd.DatetimeIndex(start_ns + (c.extra["time_ns"] - self._t0_ns), tz="UTC", name="time_utc")
        df = pd.DataFrame(cols, index=index)
        units = {
            "time_s": "s",
            "temperature_c": "°C",
            "light": self.meta.extra.get("light_units", "device units"),
            "filled": "bool",
        }
        units.update({k: ("m/s²" if k.startswith("acc_") else "rad/s") for k in cols if k.startswith(("acc_", "gyr_"))})
        df.attrs["units"] = {k: v for k, v in units.items() if k in cols}
        df.attrs["meta"] = self.meta.to_dict()
        return df

    def __repr__(self) -> str:
        m = self.meta
        return f"<{type(self).__name__} {m.device} {m.serial} {m.rate_hz:g} Hz from {m.start_utc.isoformat()} ({m.tz})>"


def _in_place_times(values: Any, factor: float) -> np.ndarray:
    """`values * factor` as float64, in place when `values` already is a writeable float64
    array (the decoders' fresh output), else in a new array."""
    if isinstance(values, np.ndarray) and values.dtype == np.float64 and values.flags.writeable:
        values *= factor
        return values
    return np.asarray(values, dtype=np.float64) * factor


def read_file_pieces(
    path: Path, decoder: Any, start: int = 0, read_bytes: int = READ_BYTES
) -> Iterator[dict[str, Any]]:
    """Feed a file's bytes from `start` through a Rust streaming decoder, then finish it.
    Reads the file as long as it is when opened, each read no larger than what is left (a
    read of n bytes allocates n, however few the file still has)."""
    with open(path, "rb") as fh:
        left = os.fstat(fh.fileno()).st_size - start
        fh.seek(start)
        size = min(FIRST_READ_BYTES, read_bytes)
        while left > 0:
            data = fh.read(min(size, left))
            if not data:
                break
            left -= len(data)
            yield decoder.feed(data)
            size = read_bytes
    yield decoder.finish()
