"""Read the UCI HAPT per-sample CSV (Reyes-Ortiz et al., Neurocomputing 2016), as prepared in
the shared data (`hapt_train_subjects.csv.gz`: columns user, session, sample, acc_{x,y,z}_g,
gyr_{x,y,z}_rad_s, label), into SI units, one recording per (user, session). 50 Hz; labels
1–6 activities, 7–12 postural transitions, −1 unlabelled."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..constants import GRAVITY_M_S2
from ..errors import FormatError

SAMPLE_RATE_HZ = 50.0
G_M_S2 = GRAVITY_M_S2  # kinetrack.constants
COLUMNS = (
    "user",
    "session",
    "sample",
    "acc_x_g",
    "acc_y_g",
    "acc_z_g",
    "gyr_x_rad_s",
    "gyr_y_rad_s",
    "gyr_z_rad_s",
    "label",
)
ACTIVITIES = (1, 2, 3, 4, 5, 6)
TRANSITIONS = (7, 8, 9, 10, 11, 12)


@dataclass
class Session:
    user: int
    session: int
    time_s: np.ndarray
    acc_m_s2: np.ndarray
    gyr_rad_s: np.ndarray
    label: np.ndarray  # int64 per sample

    @property
    def name(self) -> str:
        return f"user{self.user:02d}_s{self.session:02d}"


def read_hapt(path: Path) -> list[Session]:
    import pyarrow.csv as pacsv

    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: no such HAPT CSV file")
    try:
        table = pacsv.read_csv(path)
    except Exception as e:  # pyarrow raises its own error types for truncated/bad files
        raise FormatError(f"{path}: not a readable HAPT CSV ({e})") from None
    missing = [c for c in COLUMNS if c not in table.column_names]
    if missing:
        raise FormatError(f"{path}: missing HAPT columns {missing}")
    col = {c: table.column(c).to_numpy(zero_copy_only=False) for c in COLUMNS}
    user = col["user"].astype(np.int64)
    session = col["session"].astype(np.int64)
    key = user * 1000 + session
    out = []
    # Rows of one session are contiguous in the file; keep the file order of sessions.
    change = np.flatnonzero(np.diff(key)) + 1
    for lo, hi in zip(np.concatenate([[0], change]), np.concatenate([change, [len(key)]])):
        sample = col["sample"][lo:hi].astype(np.float64)
        if np.any(np.diff(sample) <= 0):
            raise FormatError(f"{path}: user {user[lo]} session {session[lo]}: sample numbers do not increase")
        acc = np.column_stack([col[f"acc_{a}_g"][lo:hi] for a in "xyz"]).astype(np.float64) * G_M_S2
        gyr = np.column_stack([col[f"gyr_{a}_rad_s"][lo:hi] for a in "xyz"]).astype(np.float64)
        out.append(
            Session(
                int(user[lo]), int(session[lo]), sample / SAMPLE_RATE_HZ, acc, gyr, col["label"][lo:hi].astype(np.int64)
            )
        )
    return out
