"""Import x-io Technologies Gait-Tracking CSV files (`short_walk.csv`, …) as reference trials.

Columns: `Time (s)`, `Gyroscope X/Y/Z (deg/s)`, `Accelerometer X/Y/Z (g)`. The files repeat some
rows exactly (same time and values); those are dropped. Dropped samples stay as gaps in
`time_s` (integrate over it, not over a nominal rate). The walks end where they start, so the
trial is `loop_closed` with no trajectory reference.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..constants import GRAVITY_M_S2
from ..errors import FormatError
from .reference_trial import ReferenceTrial

G = GRAVITY_M_S2  # kinetrack.constants
COLUMNS = (
    "Time (s)",
    "Gyroscope X (deg/s)",
    "Gyroscope Y (deg/s)",
    "Gyroscope Z (deg/s)",
    "Accelerometer X (g)",
    "Accelerometer Y (g)",
    "Accelerometer Z (g)",
)
SOURCE = (
    "x-io Technologies Gait-Tracking (github.com/xioTechnologies/Gait-Tracking, {name}): NGIMU on the "
    "foot, closed loop (the foot ends where it started). {dups} exact duplicate rows removed; {gaps} gaps "
    "from dropped samples kept in time_s. Imported by kinetrack.io.import_xio."
)


def read_xio_csv(path: str | Path, nominal_rate_hz: float = 400.0) -> ReferenceTrial:
    path = Path(path)
    try:
        header = path.open().readline().strip().split(",")
    except OSError as e:
        raise FormatError(f"{path}: cannot read ({e})") from e
    if tuple(h.strip() for h in header[:7]) != COLUMNS:
        raise FormatError(f"{path}: not an x-io Gait-Tracking CSV (expected columns {COLUMNS})")
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=range(7), ndmin=2)
    if data.shape[0] < 2:
        raise FormatError(f"{path}: fewer than 2 samples")
    keep = np.r_[True, np.any(np.diff(data, axis=0) != 0, axis=1)]
    dups = int(np.count_nonzero(~keep))
    data = data[keep]
    t = data[:, 0] - data[0, 0]
    if not np.all(np.diff(t) > 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise FormatError(f"{path}: time does not increase at row {i} (after removing exact duplicates)")
    dt = np.diff(t)
    gaps = int(np.count_nonzero(dt > 1.5 * np.median(dt)))
    return ReferenceTrial(
        dataset="xio-gait-tracking",
        trial=path.stem.lower(),
        placement="foot",
        side="",
        sampling_rate_hz=float(nominal_rate_hz),
        loop_closed=True,
        source=SOURCE.format(name=path.name, dups=dups, gaps=gaps),
        licence="MIT",
        time_s=t,
        gyr_rad_s=np.deg2rad(data[:, 1:4]),
        acc_m_s2=data[:, 4:7] * G,
    )
