"""Reader of BROAD-format HDF5 trials (Laidig et al. 2021, CC BY 4.0): one file per trial with
`imu_gyr` (rad/s), `imu_acc` (m/s²), `opt_quat` (scalar-first, sensor→ENU, NaN rows where the
markers were lost), `movement` (bool) and the attribute `sampling_rate`."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FormatError


@dataclass(frozen=True)
class BroadTrial:
    name: str
    time_s: np.ndarray
    gyr_rad_s: np.ndarray
    acc_m_s2: np.ndarray
    quat_ref: np.ndarray
    movement: np.ndarray
    sampling_rate_hz: float
    groups: tuple[str, ...] = ()


def trial_files(data_dir: str | Path) -> list[Path]:
    d = Path(data_dir)
    if not d.is_dir():
        raise FormatError(f"BROAD data directory {d} does not exist")
    files = sorted(d.glob("*.hdf5"))
    if not files:
        raise FormatError(f"no BROAD trials (*.hdf5) in {d}")
    return files


def trial_groups(data_dir: str | Path) -> dict[str, tuple[str, ...]]:
    """Trial name → groups from `trials.json` (empty when the file is absent)."""
    p = Path(data_dir) / "trials.json"
    if not p.exists():
        return {}
    meta = json.loads(p.read_text())
    return {name: tuple(t.get("groups", ())) for name, t in meta.get("trials", {}).items()}


def read_trial(path: str | Path, groups: dict[str, tuple[str, ...]] | None = None) -> BroadTrial:
    import h5py

    path = Path(path)
    try:
        with h5py.File(path, "r") as h:
            gyr = np.asarray(h["imu_gyr"][:], dtype=np.float64)
            acc = np.asarray(h["imu_acc"][:], dtype=np.float64)
            quat = np.asarray(h["opt_quat"][:], dtype=np.float64)
            movement = np.asarray(h["movement"][:]).astype(bool)
            rate = float(h.attrs["sampling_rate"])
    except (OSError, KeyError) as exc:
        raise FormatError(f"{path.name} is not a BROAD trial: {exc}") from exc
    n = len(gyr)
    if not (acc.shape == gyr.shape == (n, 3) and quat.shape == (n, 4) and movement.shape == (n,)):
        raise FormatError(f"{path.name}: datasets have inconsistent shapes")
    if not rate > 0:
        raise FormatError(f"{path.name}: sampling_rate {rate} is not positive")
    # BROAD samples are equidistant at `sampling_rate`; the clock is the sample index.
    time_s = np.arange(n, dtype=np.float64) / rate
    name = path.stem
    return BroadTrial(name, time_s, gyr, acc, quat, movement, rate, (groups or {}).get(name, ()))
