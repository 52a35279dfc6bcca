"""`Tracks`: the per-sample estimates of a recording (orientation, gyro bias, rest, velocity,
position, "down" in the sensor frame) with the `method` that produced each, and their file,
`tracks.parquet` (one column per scalar, written by `estimate.pipeline.process_recording`)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError, KinetrackError

TRACKS_FILE = "tracks.parquet"
_DOWN_EARTH = np.array([0.0, 0.0, -1.0])


@dataclass
class Tracks:
    """Per-sample estimates, one row per sample (float64 unless noted).

    `down_sensor` is earth's down (ENU −z) seen from the sensor: R(q)ᵀ·[0, 0, −1], a unit vector —
    the thesis's "down" vector (Fig. 6-3). `method` names the estimator of each quantity.
    """

    time_s: np.ndarray  # (N,)
    quat: np.ndarray  # (N, 4) [w, x, y, z] sensor→ENU
    gyr_bias_rad_s: np.ndarray  # (N, 3)
    rest: np.ndarray  # (N,) bool
    vel_m_s: np.ndarray  # (N, 3) earth frame
    pos_m: np.ndarray  # (N, 3) earth frame
    down_sensor: np.ndarray  # (N, 3) unit vector in the sensor frame
    method: dict[str, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    @staticmethod
    def concatenate(parts: list[Tracks]) -> Tracks:
        if not parts:
            raise KinetrackError("no samples to concatenate")
        cat = {name: np.concatenate([getattr(p, name) for p in parts]) for name in _ARRAY_FIELDS}
        return Tracks(**cat, method=dict(parts[0].method))

    def window(self, mask: np.ndarray) -> Tracks:
        """The rows selected by a boolean mask (a moment of a long recording)."""
        return Tracks(**{name: getattr(self, name)[mask] for name in _ARRAY_FIELDS}, method=dict(self.method))

    def to_table(self):
        """A pyarrow table with one column per scalar (quat_w, vel_x_m_s, ...)."""
        import pyarrow as pa

        cols: dict[str, Any] = {"time_s": self.time_s}
        for name, (prefix, suffixes, unit) in _COLUMNS.items():
            arr = getattr(self, name)
            for i, s in enumerate(suffixes):
                cols[f"{prefix}_{s}{unit}"] = arr[:, i]
        cols["rest"] = self.rest.astype(bool)
        meta = {b"kinetrack.method": json.dumps(self.method).encode()}
        return pa.table(cols).replace_schema_metadata(meta)

    @classmethod
    def from_table(cls, table) -> Tracks:
        names = set(table.column_names)

        def col(n: str) -> np.ndarray:
            if n not in names:
                raise FormatError(f"tracks table has no column {n!r}")
            return table.column(n).to_numpy()

        arrays = {"time_s": col("time_s").astype(np.float64), "rest": col("rest").astype(bool)}
        for name, (prefix, suffixes, unit) in _COLUMNS.items():
            arrays[name] = np.column_stack([col(f"{prefix}_{s}{unit}") for s in suffixes]).astype(np.float64)
        meta = table.schema.metadata or {}
        method = json.loads(meta.get(b"kinetrack.method", b"{}"))
        return cls(**arrays, method=method)


_ARRAY_FIELDS = ("time_s", "quat", "gyr_bias_rad_s", "rest", "vel_m_s", "pos_m", "down_sensor")


# Column layout of tracks.parquet: field -> (prefix, component suffixes, unit suffix).
_COLUMNS = {
    "quat": ("quat", ("w", "x", "y", "z"), ""),
    "gyr_bias_rad_s": ("gyr_bias", ("x", "y", "z"), "_rad_s"),
    "vel_m_s": ("vel", ("x", "y", "z"), "_m_s"),
    "pos_m": ("pos", ("x", "y", "z"), "_m"),
    "down_sensor": ("down", ("x", "y", "z"), ""),
}


def down_in_sensor(quat: np.ndarray) -> np.ndarray:
    """Earth's down (ENU −z) in the sensor frame for each sensor→earth quaternion."""
    from .. import _core

    quat = np.asarray(quat, dtype=np.float64)
    conj = quat * np.array([1.0, -1.0, -1.0, -1.0])
    return _core.quat_rotate(conj, np.broadcast_to(_DOWN_EARTH, (quat.shape[0], 3)))


def read_tracks(path: str | Path) -> Tracks:
    """Tracks written by `process_recording` (a recording directory or the parquet file)."""
    import pyarrow.parquet as pq

    path = Path(path)
    file = path / TRACKS_FILE if path.is_dir() else path
    if not file.is_file():
        raise FormatError(f"{file}: no tracks; run `kinetrack process` on the recording first")
    from ..io.atomic import check_output

    check_output(file)  # only the tracks its commit listed, byte for byte
    try:
        table = pq.read_table(file)
    except Exception as exc:  # pyarrow raises several types for a damaged file
        raise FormatError(f"{file}: not a readable parquet file ({exc})") from None
    return Tracks.from_table(table)
