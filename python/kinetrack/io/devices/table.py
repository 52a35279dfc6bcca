"""Samples in a table: a generic CSV or Parquet file read through a column map (which
columns hold time and the axes, what the time stamps are, which units the values are in), and
ActiLife's RAW CSV export (recognised by its banner; start time and rate from its header).

Time stamps may be ISO 8601 (with an offset, or naive plus the map's zone), epoch seconds /
milliseconds / nanoseconds (UTC), or seconds elapsed since a stated start; without a time column
samples sit at start + i / rate. Naive times without a zone are refused, never guessed."""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, fields
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from ... import timebase
from ...errors import FormatError, KinetrackError
from .base import G_M_S2, DeviceRecording

ACC_UNITS = {"g": 1.0, "mg": 1e-3, "m/s2": 1.0 / G_M_S2, "m/s^2": 1.0 / G_M_S2}
GYR_UNITS = {"deg/s": 1.0, "dps": 1.0, "rad/s": 180.0 / np.pi}
TIME_FORMATS = ("iso", "epoch_s", "epoch_ms", "epoch_ns", "elapsed_s")
ROWS_PER_READ = 200_000
ACTILIFE_BANNER = b"Data File Created By ActiGraph"


@dataclass(frozen=True)
class ColumnMap:
    """Where a table keeps its samples. `acc`: the three acceleration columns; `time`: the
    time column or None (then `start` + i / `rate_hz`); `time_format`: one of TIME_FORMATS;
    `tz`: zone of naive ISO times and of `start` when it is naive (also the patient's zone
    unless the caller gives another); units as in ACC_UNITS / GYR_UNITS."""

    acc: tuple[str, str, str]
    acc_unit: str = "g"
    time: str | None = None
    time_format: str = "iso"
    tz: str | None = None
    start: str | None = None
    rate_hz: float | None = None
    gyr: tuple[str, str, str] | None = None
    gyr_unit: str = "deg/s"
    temperature: str | None = None
    skip_rows: int = 0

    def __post_init__(self) -> None:
        if len(self.acc) != 3:
            raise KinetrackError(f"columns.acc must name three columns; got {list(self.acc)}")
        if self.gyr is not None and len(self.gyr) != 3:
            raise KinetrackError(f"columns.gyr must name three columns; got {list(self.gyr)}")
        if self.acc_unit not in ACC_UNITS:
            raise KinetrackError(f"columns.acc_unit {self.acc_unit!r} is not one of {sorted(ACC_UNITS)}")
        if self.gyr_unit not in GYR_UNITS:
            raise KinetrackError(f"columns.gyr_unit {self.gyr_unit!r} is not one of {sorted(GYR_UNITS)}")
        if self.time_format not in TIME_FORMATS:
            raise KinetrackError(f"columns.time_format {self.time_format!r} is not one of {list(TIME_FORMATS)}")
        if self.time is None or self.time_format == "elapsed_s":
            if self.start is None:
                raise KinetrackError("without absolute time stamps the column map needs `start` (ISO 8601)")
            if self.time is None and not (self.rate_hz and self.rate_hz > 0):
                raise KinetrackError("without a time column the column map needs `rate_hz`")
        if self.tz is not None:
            timebase.check_zone(self.tz)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ColumnMap:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise KinetrackError(f"unknown column-map keys {unknown}; known: {sorted(known)}")
        d = dict(d)
        for k in ("acc", "gyr"):
            if d.get(k) is not None:
                d[k] = tuple(d[k])
        return cls(**d)


def _instant(text: str, tz: str | None) -> datetime:
    try:
        t = datetime.fromisoformat(text)
    except ValueError:
        raise KinetrackError(f"start {text!r} is not ISO 8601") from None
    if t.tzinfo is None:
        if tz is None:
            raise timebase.ZoneError(f"start {text!r} has no UTC offset; give the column map's tz")
        t = timebase.localize(t, tz)
    return t.astimezone(timezone.utc)


def sniff_parquet(head: bytes) -> bool:
    return head[:4] == b"PAR1"


def sniff_actilife(head: bytes) -> bool:
    return ACTILIFE_BANNER in head[:200]


def _utc_ns(values: Any, cm: ColumnMap, start_ns: int | None) -> np.ndarray:
    import pandas as pd

    if cm.time_format == "iso":
        idx = pd.DatetimeIndex(pd.to_datetime(pd.Series(values), format="ISO8601", utc=False))
        if idx.tz is None:
            if cm.tz is None:
                raise timebase.ZoneError(
                    f"column {cm.time!r} holds naive times (no UTC offset); give the column map's tz"
                )
            idx = idx.tz_localize(cm.tz, ambiguous="infer", nonexistent="raise")
        return idx.tz_convert("UTC").asi8
    v = np.asarray(values, dtype=np.float64)
    if cm.time_format == "epoch_s":
        return np.round(v * 1e9).astype(np.int64)
    if cm.time_format == "epoch_ms":
        return np.round(v * 1e6).astype(np.int64)
    if cm.time_format == "epoch_ns":
        return np.asarray(values, dtype=np.int64)
    return start_ns + np.round(v * 1e9).astype(np.int64)  # elapsed_s


class TableRecording(DeviceRecording):
    """A CSV or Parquet file read through a ColumnMap, in row blocks."""

    def __init__(
        self, path: str | Path, columns: ColumnMap | dict[str, Any], tz: str | None = None, kind: str | None = None
    ) -> None:
        super().__init__(path)
        self.columns = columns if isinstance(columns, ColumnMap) else ColumnMap.from_dict(columns)
        cm = self.columns
        self.kind = kind or ("parquet" if self.path.suffix.lower() in (".parquet", ".pq") else "csv")
        self._start_ns = None if cm.start is None else int(_instant(cm.start, cm.tz).timestamp() * 1e9)
        zone = tz or cm.tz
        self.meta = self._make_meta(
            device_offset_s=0.0,
            tz=zone,
            format=self.kind,
            device="table",
            serial="",
            rate_hz=float(cm.rate_hz) if cm.rate_hz else self._measured_rate(),
            range_g=None,
            gyro_range_dps=None,
            has_gyro=cm.gyr is not None,
            channels=["acc"] + (["gyr"] if cm.gyr else []) + (["temperature_c"] if cm.temperature else []),
            extra={"columns": {f.name: getattr(cm, f.name) for f in fields(cm)}},
        )
        self.meta.zone_source = "argument" if zone else "file (UTC)"

    def _measured_rate(self) -> float:
        pieces = self._pieces()
        try:
            for piece in pieces:
                t = piece["time_ns"]
                if len(t) > 1:
                    return float((len(t) - 1) / ((t[-1] - t[0]) / 1e9))
        finally:
            pieces.close()
        return float("nan")

    def _frames(self) -> Iterator[Any]:
        cm = self.columns
        use = (
            list(cm.acc)
            + (list(cm.gyr) if cm.gyr else [])
            + ([cm.time] if cm.time else [])
            + ([cm.temperature] if cm.temperature else [])
        )
        try:
            if self.kind == "parquet":
                import pyarrow.parquet as pq

                pf = pq.ParquetFile(self.path)
                for batch in pf.iter_batches(batch_size=ROWS_PER_READ, columns=use):
                    yield batch.to_pandas()
            else:
                import pandas as pd

                yield from pd.read_csv(self.path, usecols=use, skiprows=cm.skip_rows, chunksize=ROWS_PER_READ)
        except (KeyError, ValueError) as exc:
            raise FormatError(f"{self.path.name}: the column map does not fit this file ({exc})") from None

    def _pieces(self) -> Iterator[dict[str, Any]]:
        cm = self.columns
        done = 0
        for df in self._frames():
            n = len(df)
            if cm.time is None:
                t = self._start_ns + np.round((done + np.arange(n)) * (1e9 / cm.rate_hz)).astype(np.int64)
            else:
                t = _utc_ns(df[cm.time].to_numpy(), cm, self._start_ns)
            acc = df[list(cm.acc)].to_numpy(dtype=np.float64) * ACC_UNITS[cm.acc_unit]
            piece: dict[str, Any] = {"time_ns": t, "acc_g": acc, "issues": []}
            if cm.gyr:
                piece["gyr_dps"] = df[list(cm.gyr)].to_numpy(dtype=np.float64) * GYR_UNITS[cm.gyr_unit]
            if cm.temperature:
                piece["temperature_c"] = df[cm.temperature].to_numpy(dtype=np.float64)
            bad = ~np.isfinite(acc).all(axis=1)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise FormatError(
                    f"{self.path.name}: row {done + i + 1} has a missing or non-numeric acceleration value"
                )
            done += n
            yield piece


def actilife_columns(path: Path) -> tuple[ColumnMap, dict[str, str]]:
    """The column map of an ActiLife RAW CSV export from its 10-line header: rate from the
    banner ("at 30 Hz"), start from "Start Date" / "Start Time" (device local clock)."""
    with open(path, encoding="utf-8-sig", errors="replace") as fh:
        lines = [next(fh, "") for _ in range(11)]
    banner = lines[0]
    m = re.search(r"at (\d+(?:\.\d+)?) Hz", banner)
    fmt = re.search(r"date format (\S+)", banner)
    info = {}
    for ln in lines[1:10]:
        mm = re.match(r"\s*(Serial Number|Start Time|Start Date|Download Time|Download Date)[: ]\s*(.*)", ln)
        if mm:
            info[mm.group(1)] = mm.group(2).strip()
    if not m or "Start Date" not in info or "Start Time" not in info:
        raise FormatError(f"{path.name}: an ActiLife CSV header without its rate or start")
    order = (fmt.group(1) if fmt else "M/d/yyyy").lower()
    parts = [int(p) for p in info["Start Date"].split("/")]
    month, day, year = (parts[0], parts[1], parts[2]) if order.startswith("m") else (parts[1], parts[0], parts[2])
    start = datetime.fromisoformat(f"{year:04d}-{month:02d}-{day:02d}T{info['Start Time']}")
    header = [c.strip() for c in lines[10].split(",")]
    acc = tuple(c for c in header if c.startswith("Accelerometer"))
    if len(acc) != 3:
        raise FormatError(f"{path.name}: ActiLife CSV without three Accelerometer columns ({header})")
    return (
        ColumnMap(acc=acc, acc_unit="g", start=start.isoformat(), tz="UTC", rate_hz=float(m.group(1)), skip_rows=10),
        {"banner": banner.strip("- \n"), **info},
    )


class ActiLifeCsvRecording(TableRecording):
    """ActiLife RAW CSV: the header's start is the device's local clock, with no zone in the
    file; the caller's `tz` places it, else it is taken as UTC (and said so)."""

    def __init__(self, path: str | Path, tz: str | None = None) -> None:
        cm, info = actilife_columns(Path(path))
        if tz is not None:
            cm = ColumnMap(**{**{f.name: getattr(cm, f.name) for f in fields(cm)}, "tz": tz})
        super().__init__(path, cm, tz=tz, kind="actilife_csv")
        self.meta.device = "ActiGraph (ActiLife CSV)"
        self.meta.serial = info.get("Serial Number", "")
        self.meta.zone_source = "argument" if tz else "assumed"
        self.meta.extra.update(info)
