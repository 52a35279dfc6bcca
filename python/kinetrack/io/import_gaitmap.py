"""Import the gaitmap example data (mad-lab-fau/gaitmap `example_data/`) as reference trials,
one per foot.

- `imu_sample.csv`: two header rows (sensor, axis), NilsPod IMUs at 204.8 Hz on the lateral shoe,
  acc in m/s², gyr in deg/s, gaitmap's sensor frames (kept as recorded; gyr → rad/s);
- `mocap_sample.csv`: marker positions in mm at 100 Hz, time aligned with the IMU; the heel
  marker (`L_FCC` / `R_FCC`) becomes `ref_pos_m` (the mocap frame is right-handed z-up);
- `stride_events_sample.csv`: strides per foot in IMU samples (start/end at minimum velocity in
  stance, `ic`, `pre_ic`); stride length = horizontal heel displacement from start to end.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import FormatError
from .reference_trial import ReferenceTrial

IMU_RATE_HZ = 204.8
MOCAP_RATE_HZ = 100.0
SIDES = ("left", "right")
SOURCE = (
    "gaitmap example data (github.com/mad-lab-fau/gaitmap, example_data/), cut from the "
    "SensorPositionComparison 2019 dataset (Küderle et al., PLOS ONE 17(6):e0269567, 2022). NilsPod IMU on "
    "the lateral shoe, gaitmap sensor frame. Reference: heel marker ({marker}) of optical motion capture at "
    "100 Hz; strides and initial contacts from motion capture; stride length = horizontal heel-marker "
    "displacement from stride start to end. Imported by kinetrack.io.import_gaitmap."
)


def _csv_two_headers(path: Path) -> tuple[list[str], list[str], np.ndarray]:
    try:
        with path.open() as f:
            h1 = f.readline().rstrip("\n").split(",")
            h2 = f.readline().rstrip("\n").split(",")
    except OSError as e:
        raise FormatError(f"{path}: cannot read ({e})") from e
    data = np.genfromtxt(path, delimiter=",", skip_header=2)
    return h1, h2, np.atleast_2d(data)


def read_gaitmap_example(directory: str | Path, side: str) -> ReferenceTrial:
    if side not in SIDES:
        raise FormatError(f"side must be one of {SIDES}; got {side!r}")
    d = Path(directory)
    sensors, axes, imu = _csv_two_headers(d / "imu_sample.csv")
    cols = {(s, a): i for i, (s, a) in enumerate(zip(sensors, axes))}
    try:
        acc = imu[:, [cols[(f"{side}_sensor", f"acc_{a}")] for a in "xyz"]]
        gyr = np.deg2rad(imu[:, [cols[(f"{side}_sensor", f"gyr_{a}")] for a in "xyz"]])
    except KeyError as e:
        raise FormatError(f"{d / 'imu_sample.csv'}: no column {e} (not gaitmap's imu_sample.csv?)") from None
    markers, maxes, mocap = _csv_two_headers(d / "mocap_sample.csv")
    marker = ("L" if side == "left" else "R") + "_FCC"
    mcols = {(m, a): i for i, (m, a) in enumerate(zip(markers, maxes))}
    try:
        ref_pos = mocap[:, [mcols[(marker, a)] for a in "xyz"]] / 1000.0
    except KeyError as e:
        raise FormatError(f"{d / 'mocap_sample.csv'}: no column {e}") from None
    ref_t = np.arange(len(ref_pos)) / MOCAP_RATE_HZ
    ev = np.genfromtxt(d / "stride_events_sample.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    ev = ev[ev["foot"] == side]
    start_s, end_s = ev["start"] / IMU_RATE_HZ, ev["end"] / IMU_RATE_HZ
    ok = np.all(np.isfinite(ref_pos), axis=1)

    def at(ts: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(ts, ref_t[ok], ref_pos[ok, i]) for i in range(2)])

    length = np.linalg.norm(at(end_s) - at(start_s), axis=1)
    ics = np.unique(np.concatenate([ev["pre_ic"], ev["ic"]]))
    ics = ics[np.isfinite(ics)] / IMU_RATE_HZ
    return ReferenceTrial(
        dataset="gaitmap-example",
        trial=side,
        placement="foot",
        side=side,
        sampling_rate_hz=IMU_RATE_HZ,
        loop_closed=False,
        source=SOURCE.format(marker=marker),
        licence="MIT",
        time_s=np.arange(len(imu)) / IMU_RATE_HZ,
        gyr_rad_s=gyr,
        acc_m_s2=acc,
        ref={
            "ref_time_s": ref_t,
            "ref_pos_m": ref_pos,
            "ref_stride_start_s": start_s,
            "ref_stride_end_s": end_s,
            "ref_stride_length_m": length,
            "ref_ic_time_s": ics,
        },
    )
