"""Read SisFall (Sucerquia et al., Sensors 2017) trials into SI units, and a subject's trials
concatenated into one continuous stream with the trial boundaries (for judging a fall
detector on a stream rather than on isolated clips).

Layout: one folder per subject (`SA01`, `SE01`, …), one file per trial
`<code>_<subject>_R<nn>.txt` or `.txt.gz`; 200 Hz; rows of nine integers ending in `;`:
ADXL345 acc (x, y, z), ITG3200 gyro (x, y, z), MMA8451Q acc (x, y, z), raw counts. We use the
ADXL345 (±16 g, 13 bit: g = 32/2¹³ · count) and the ITG3200 (±2000 °/s, 16 bit:
°/s = 4000/2¹⁶ · count), as the dataset's Readme gives them. Worn at the waist.
"""

from __future__ import annotations

import gzip
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..constants import GRAVITY_M_S2
from ..errors import FormatError

SAMPLE_RATE_HZ = 200.0
G_M_S2 = GRAVITY_M_S2  # kinetrack.constants
ACC_M_S2_PER_COUNT = 32.0 / 2**13 * G_M_S2
GYR_RAD_S_PER_COUNT = np.deg2rad(4000.0 / 2**16)
_NAME = re.compile(r"^([DF]\d\d)_([A-Z]{2}\d\d)_R(\d\d)\.txt(\.gz)?$")


@dataclass
class Trial:
    code: str  # D01..D19 (ADL) or F01..F15 (fall)
    subject: str
    repetition: int
    path: Path
    acc_m_s2: np.ndarray
    gyr_rad_s: np.ndarray

    @property
    def is_fall(self) -> bool:
        return self.code.startswith("F")

    @property
    def name(self) -> str:
        return f"{self.code}_{self.subject}_R{self.repetition:02d}"


@dataclass
class SubjectStream:
    """A subject's trials back to back at 200 Hz; trial k covers [start_s[k], end_s[k])."""

    subject: str
    time_s: np.ndarray
    acc_m_s2: np.ndarray
    gyr_rad_s: np.ndarray
    trials: list[str] = field(default_factory=list)
    codes: list[str] = field(default_factory=list)
    start_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    end_s: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def is_fall(self) -> np.ndarray:
        return np.array([c.startswith("F") for c in self.codes], dtype=bool)

    @property
    def elderly(self) -> bool:
        return self.subject.startswith("SE")


def trial_files(folder: Path) -> list[Path]:
    return sorted(p for p in Path(folder).iterdir() if _NAME.match(p.name))


def read_trial(path: Path) -> Trial:
    path = Path(path)
    m = _NAME.match(path.name)
    if not m:
        raise FormatError(f"{path}: not a SisFall trial name (<code>_<subject>_R<nn>.txt[.gz])")
    opener = gzip.open if path.suffix == ".gz" else open
    try:
        with opener(path, "rt") as f:
            text = f.read()
    except (OSError, EOFError) as e:
        raise FormatError(f"{path}: cannot read ({e}); truncated or not gzip?") from None
    rows = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if not rows:
        raise FormatError(f"{path}: no samples")
    data = np.empty((len(rows), 9))
    for i, ln in enumerate(rows):
        parts = ln.rstrip(";").split(",")
        if len(parts) != 9 or not ln.endswith(";"):
            raise FormatError(
                f"{path} line {i + 1}: expected 9 integers ending in ';', got {ln[:60]!r} (truncated file?)"
            )
        try:
            data[i] = [int(p) for p in parts]
        except ValueError:
            raise FormatError(f"{path} line {i + 1}: not integers: {ln[:60]!r}") from None
    return Trial(
        code=m.group(1),
        subject=m.group(2),
        repetition=int(m.group(3)),
        path=path,
        acc_m_s2=data[:, 0:3] * ACC_M_S2_PER_COUNT,
        gyr_rad_s=data[:, 3:6] * GYR_RAD_S_PER_COUNT,
    )


def subjects(data: Path) -> list[Path]:
    """Subject folders (those holding at least one trial file), sorted."""
    data = Path(data)
    if not data.is_dir():
        raise FormatError(f"{data}: not a SisFall folder (one folder per subject)")
    out = [p for p in sorted(data.iterdir()) if p.is_dir() and trial_files(p)]
    if not out:
        raise FormatError(f"{data}: no subject folders with SisFall trial files")
    return out


def read_subject(folder: Path) -> SubjectStream:
    """All of a subject's trials concatenated in name order into one stream."""
    files = trial_files(folder)
    if not files:
        raise FormatError(f"{folder}: no SisFall trial files")
    trials = [read_trial(p) for p in files]
    n = np.array([len(t.acc_m_s2) for t in trials])
    start = np.concatenate([[0], np.cumsum(n)[:-1]]) / SAMPLE_RATE_HZ
    total = int(n.sum())
    return SubjectStream(
        subject=Path(folder).name,
        time_s=np.arange(total) / SAMPLE_RATE_HZ,
        acc_m_s2=np.concatenate([t.acc_m_s2 for t in trials]),
        gyr_rad_s=np.concatenate([t.gyr_rad_s for t in trials]),
        trials=[t.name for t in trials],
        codes=[t.code for t in trials],
        start_s=start,
        end_s=start + n / SAMPLE_RATE_HZ,
    )
