"""Reader and writer of the kinetrack reference-trial HDF5 format.

One file per trial (`<dataset>__<trial>.h5`): root attributes `dataset`, `trial`, `placement`,
`side`, `sampling_rate_hz`, `loop_closed`, `source`, `licence` (+ optional `subject_height_m`,
`sensor_height_m`, `leg_length_m`); datasets `time_s`, `gyr_rad_s`, `acc_m_s2` and the optional
references (`ref_*`). The format is documented in `/work/shared/data/README.md` and
`docs/position.md`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError

REQUIRED_ATTRS = ("dataset", "trial", "placement", "side", "sampling_rate_hz", "loop_closed", "source", "licence")
OPTIONAL_ATTRS = ("subject_height_m", "sensor_height_m", "leg_length_m")
PLACEMENTS = ("foot", "lower_back")
REF_DATASETS = (
    "ref_time_s",
    "ref_pos_m",
    "ref_stride_start_s",
    "ref_stride_end_s",
    "ref_stride_length_m",
    "ref_stride_speed_m_s",
    "ref_bout_start_s",
    "ref_bout_end_s",
    "ref_bout_speed_m_s",
    "ref_bout_cadence_spm",
    "ref_bout_stride_length_m",
    "ref_ic_time_s",
)


@dataclass
class ReferenceTrial:
    dataset: str
    trial: str
    placement: str
    side: str
    sampling_rate_hz: float
    loop_closed: bool
    source: str
    licence: str
    time_s: np.ndarray
    gyr_rad_s: np.ndarray
    acc_m_s2: np.ndarray
    ref: dict[str, np.ndarray] = field(default_factory=dict)
    subject_height_m: float | None = None
    sensor_height_m: float | None = None
    leg_length_m: float | None = None

    @property
    def name(self) -> str:
        return f"{self.dataset}__{self.trial}"

    def validate(self) -> None:
        n = len(self.time_s)
        if self.placement not in PLACEMENTS:
            raise FormatError(f"{self.name}: placement {self.placement!r} is not one of {PLACEMENTS}")
        for name, arr in (("gyr_rad_s", self.gyr_rad_s), ("acc_m_s2", self.acc_m_s2)):
            if arr.shape != (n, 3):
                raise FormatError(f"{self.name}: {name} has shape {arr.shape}, expected ({n}, 3)")
        if n < 2 or not np.all(np.diff(self.time_s) > 0):
            raise FormatError(f"{self.name}: time_s must strictly increase (and hold ≥ 2 samples)")
        pairs = [
            ("ref_time_s", "ref_pos_m"),
            ("ref_stride_start_s", "ref_stride_end_s", "ref_stride_length_m"),
            ("ref_bout_start_s", "ref_bout_end_s"),
        ]
        for group in pairs:
            present = [g for g in group if g in self.ref]
            if present and len(present) != len(group):
                raise FormatError(f"{self.name}: {present} given without {sorted(set(group) - set(present))}")
            if present and len({len(self.ref[g]) for g in present}) != 1:
                raise FormatError(f"{self.name}: {present} have different lengths")


def read_reference_trial(path: str | Path) -> ReferenceTrial:
    import h5py

    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise FormatError(f"{path}: not a readable HDF5 reference trial ({e})") from e
    with f:
        missing = [a for a in REQUIRED_ATTRS if a not in f.attrs]
        missing += [d for d in ("time_s", "gyr_rad_s", "acc_m_s2") if d not in f]
        if missing:
            raise FormatError(f"{path}: not a kinetrack reference trial, missing {missing}")
        attrs: dict[str, Any] = {a: _attr(f.attrs[a]) for a in REQUIRED_ATTRS}
        opt = {a: float(f.attrs[a]) for a in OPTIONAL_ATTRS if a in f.attrs}
        trial = ReferenceTrial(
            dataset=str(attrs["dataset"]),
            trial=str(attrs["trial"]),
            placement=str(attrs["placement"]),
            side=str(attrs["side"]),
            sampling_rate_hz=float(attrs["sampling_rate_hz"]),
            loop_closed=bool(attrs["loop_closed"]),
            source=str(attrs["source"]),
            licence=str(attrs["licence"]),
            time_s=np.asarray(f["time_s"][()], dtype=np.float64),
            gyr_rad_s=np.asarray(f["gyr_rad_s"][()], dtype=np.float64),
            acc_m_s2=np.asarray(f["acc_m_s2"][()], dtype=np.float64),
            ref={d: np.asarray(f[d][()], dtype=np.float64) for d in REF_DATASETS if d in f},
            **opt,
        )
    trial.validate()
    return trial


def write_reference_trial(path: str | Path, trial: ReferenceTrial) -> Path:
    import h5py

    trial.validate()
    path = Path(path)
    with h5py.File(path, "w") as f:
        for a in REQUIRED_ATTRS:
            f.attrs[a] = getattr(trial, a)
        for a in OPTIONAL_ATTRS:
            v = getattr(trial, a)
            if v is not None:
                f.attrs[a] = float(v)
        for name in ("time_s", "gyr_rad_s", "acc_m_s2"):
            f.create_dataset(
                name, data=np.asarray(getattr(trial, name), dtype=np.float64), compression="gzip", compression_opts=6
            )
        for name, arr in trial.ref.items():
            if name not in REF_DATASETS:
                raise FormatError(f"unknown reference dataset {name!r}; known: {REF_DATASETS}")
            f.create_dataset(name, data=np.asarray(arr, dtype=np.float64), compression="gzip", compression_opts=6)
    return path


def list_reference_trials(directory: str | Path) -> list[Path]:
    directory = Path(directory)
    if not directory.is_dir():
        raise FormatError(f"{directory}: not a directory of reference trials")
    return sorted(directory.glob("*__*.h5"))


def _attr(v: Any) -> Any:
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v
