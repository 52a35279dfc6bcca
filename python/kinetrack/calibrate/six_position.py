"""Six-position (or more orientations) accelerometer calibration.

Hold the sensor still in ≥ 6 orientations spread over the sphere (each axis up and down; ≥ 9
for the misalignment terms), moving between them. The core finds the static poses in the
continuous recording, averages each, and fits offset, scale (and misalignment) so that every
pose reads |a| = g. The fit is folded into the profile the recording was calibrated with.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _core
from .profile import Profile, load_profile


@dataclass(frozen=True)
class StaticPoses:
    start: np.ndarray  # (K,) first sample index
    stop: np.ndarray  # (K,) one past the last sample
    start_time_s: np.ndarray  # (K,)
    stop_time_s: np.ndarray  # (K,)
    mean_acc_m_s2: np.ndarray  # (K, 3)
    mean_gyr_rad_s: np.ndarray  # (K, 3)
    std_acc_m_s2: np.ndarray  # (K, 3)

    def __len__(self) -> int:
        return len(self.start)


@dataclass(frozen=True)
class SixPositionResult:
    model: str  # "diagonal" (offset + scale) or "full" (+ misalignment)
    offset_m_s2: np.ndarray  # (3,) b in acc_true = T (acc − b)
    matrix: np.ndarray  # (3, 3) T, upper triangular
    residual_m_s2: np.ndarray  # (K,) |a_k| − g after the fit
    residual_rms_m_s2: float
    residual_max_m_s2: float
    initial_rms_m_s2: float  # the same before the fit
    condition: float  # of the fit's Jacobian; large = poses do not determine the unknowns
    n_poses: int
    poses: StaticPoses | None = None

    def report(self) -> dict[str, Any]:
        r = {
            k: getattr(self, k)
            for k in (
                "model",
                "offset_m_s2",
                "matrix",
                "residual_rms_m_s2",
                "residual_max_m_s2",
                "initial_rms_m_s2",
                "condition",
                "n_poses",
            )
        }
        if self.poses is not None:
            r["pose_times_s"] = np.column_stack([self.poses.start_time_s, self.poses.stop_time_s])
        return r


def find_static_poses(
    time_s: Any,
    acc_m_s2: Any,
    gyr_rad_s: Any,
    *,
    window_s: float | None = None,
    min_duration_s: float | None = None,
    gyr_std_max_rad_s: float | None = None,
    acc_std_max_m_s2: float | None = None,
) -> StaticPoses:
    """Static segments of a continuous recording (core `calib_static_segments`)."""
    d = _core.calib_static_segments(
        time_s, acc_m_s2, gyr_rad_s, window_s, min_duration_s, gyr_std_max_rad_s, acc_std_max_m_s2
    )
    t = np.asarray(time_s, dtype=np.float64)
    start = np.asarray(d["start"], dtype=np.int64)
    stop = np.asarray(d["stop"], dtype=np.int64)
    return StaticPoses(
        start=start,
        stop=stop,
        start_time_s=t[start],
        stop_time_s=t[stop - 1] if len(stop) else t[:0],
        mean_acc_m_s2=d["mean_acc_m_s2"].reshape(-1, 3),
        mean_gyr_rad_s=d["mean_gyr_rad_s"].reshape(-1, 3),
        std_acc_m_s2=d["std_acc_m_s2"].reshape(-1, 3),
    )


def fit_six_position(mean_acc_m_s2: Any, model: str = "auto", poses: StaticPoses | None = None) -> SixPositionResult:
    """Fit from per-pose mean readings (K, 3) in m/s² (core `calib_fit_six_position`)."""
    d = _core.calib_fit_six_position(mean_acc_m_s2, model)
    return SixPositionResult(
        model=d["model"],
        offset_m_s2=d["offset_m_s2"],
        matrix=d["matrix"],
        residual_m_s2=d["residual_m_s2"],
        residual_rms_m_s2=float(d["residual_rms_m_s2"]),
        residual_max_m_s2=float(d["residual_max_m_s2"]),
        initial_rms_m_s2=float(d["initial_rms_m_s2"]),
        condition=float(d["condition"]),
        n_poses=int(d["n_poses"]),
        poses=poses,
    )


def six_position_calibration(
    profile: Profile | str,
    mean_acc_m_s2: Any = None,
    *,
    time_s: Any = None,
    acc_m_s2: Any = None,
    gyr_rad_s: Any = None,
    model: str = "auto",
    window_s: float | None = None,
    min_duration_s: float | None = None,
    name: str | None = None,
) -> Profile:
    """The profile with a fitted accelerometer correction folded in.

    Give either per-pose means `mean_acc_m_s2` (K, 3), or a continuous recording
    (`time_s`, `acc_m_s2`, `gyr_rad_s`) calibrated with `profile`, whose static poses are found
    automatically. The fit report is the last entry of the returned profile's `history`.
    """
    p = load_profile(profile)
    poses = None
    if mean_acc_m_s2 is None:
        if time_s is None or acc_m_s2 is None or gyr_rad_s is None:
            raise TypeError("give mean_acc_m_s2, or time_s, acc_m_s2 and gyr_rad_s of a recording")
        poses = find_static_poses(time_s, acc_m_s2, gyr_rad_s, window_s=window_s, min_duration_s=min_duration_s)
        mean_acc_m_s2 = poses.mean_acc_m_s2
    fit = fit_six_position(mean_acc_m_s2, model, poses)
    out = p.with_acc_correction(fit.offset_m_s2, fit.matrix).with_history("six-position", **fit.report())
    return out.with_updates(name=name) if name else out
