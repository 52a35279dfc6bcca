"""Gait from a trunk / lower-back sensor: initial contacts (Rust core), then bouts and their
parameters, step lengths from step-and-heading (Rust core, `nav::pdr`) and per-bout distance,
walking speed and stride length. Python only orchestrates: orientation if none is given, then
the core; the per-bout sums are bookkeeping."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import _core
from ..constants import DEFAULT_SENSOR_HEIGHT_M


def initial_contacts(time_s, acc_m_s2, gyr_rad_s, quat=None, **params: Any) -> np.ndarray:
    """Sample indices of initial contacts. `quat` (sensor→ENU) defaults to the kinetrack
    filter's estimate from the same samples."""
    time_s = np.asarray(time_s, dtype=np.float64)
    if quat is None:
        from ..estimate.orientation import estimate_orientation

        quat = estimate_orientation(time_s, acc_m_s2, gyr_rad_s)["quat"]
    return _core.detect_initial_contacts(time_s, acc_m_s2, gyr_rad_s, quat, **params)


# Lower-back sensor height over body height, for a person whose height is known but not the
# sensor's: the pendulum length of the step model is the sensor's height above the floor (as
# Mobilise-D's), and a belt-worn sensor at L4–L5 sits at 0.606 × (HA/001: 0.964 m of 1.59 m)
# and 0.580 × (MS/001: 0.975 of 1.68 m) body height on the two development participants; their
# mean. docs/analysis.md "Stride length and walking speed".
SENSOR_HEIGHT_PER_BODY_HEIGHT = 0.593


def pendulum_length_m(sensor_height_m: float | None = None, height_m: float | None = None) -> tuple[float, str]:
    """The step model's pendulum length and where it came from: the measured sensor height
    (`"sensor_height"`), else `SENSOR_HEIGHT_PER_BODY_HEIGHT` × the person's body height
    (`"body_height"`), else the population value `DEFAULT_SENSOR_HEIGHT_M`
    (`"population_default"`: step lengths then scale with √(true / 0.93 m) for this person)."""
    for name, v, lo, hi in (("sensor_height_m", sensor_height_m, 0.3, 1.6), ("height_m", height_m, 0.5, 2.6)):
        if v is not None and not (np.isfinite(v) and lo <= float(v) <= hi):
            from ..errors import KinetrackError

            raise KinetrackError(f"{name} = {v} is not a person's (expected {lo}–{hi} m; cm instead of m?)")
    if sensor_height_m is not None:
        return float(sensor_height_m), "sensor_height"
    if height_m is not None:
        return SENSOR_HEIGHT_PER_BODY_HEIGHT * float(height_m), "body_height"
    return DEFAULT_SENSOR_HEIGHT_M, "population_default"


def step_lengths(
    time_s, acc_m_s2, quat, ic_time_s, sensor_height_m: float | None = None, **params: Any
) -> dict[str, np.ndarray]:
    """Per-step `step_start_s`, `step_end_s`, `step_length_m` between consecutive initial
    contacts, from the core's step-and-heading model (inverted pendulum on the vertical
    excursion, `nav::pdr`), and per-step QC `clipped` (a sample at the accelerometer range,
    when `acc_range_m_s2` is given) and `n_samples`. Pauses (contacts > `max_step_s` apart) are
    not steps."""
    h = DEFAULT_SENSOR_HEIGHT_M if sensor_height_m is None else float(sensor_height_m)
    out = _core.nav_step_heading(
        np.asarray(time_s, dtype=np.float64),
        np.asarray(quat, dtype=np.float64),
        np.asarray(acc_m_s2, dtype=np.float64),
        np.asarray(ic_time_s, dtype=np.float64),
        sensor_height_m=h,
        **params,
    )
    return {k: np.asarray(out[k]) for k in ("step_start_s", "step_end_s", "step_length_m", "clipped", "n_samples")}


def bout_distance_speed(bouts: dict[str, np.ndarray], steps: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per walking bout (core `bout_lengths`): `distance_m` (sum of the lengths of the steps
    within [start_s, end_s]), `walking_speed_m_s` = distance / duration (what `bench position`
    compares with the reference's bout speed), `stride_length_m` = twice the mean step length,
    `n_length_steps` (a bout without any gets NaN) and `n_clipped_steps` (steps that reached
    the accelerometer's range: their lengths are cut)."""
    clipped = steps.get("clipped")
    if clipped is None:
        clipped = np.zeros(len(steps["step_start_s"]), dtype=bool)
    return _core.bout_lengths(
        bouts["start_s"], bouts["end_s"], steps["step_start_s"], steps["step_end_s"], steps["step_length_m"], clipped
    )
