"""Running the navigation methods of the Rust core by sensor placement (the registry
`estimate.methods`: POSITION_METHODS, and each placement's default in PLACEMENTS).

- foot → ``zupt-stride``: stride-wise zero-velocity integration over the stance the adaptive
  detector finds (tilt re-levelled at each stance, velocity drift removed per swing; latency one
  stride); ``zupt``: strapdown ESKF with zero-velocity and zero-angular-rate updates,
  RTS-smoothed; ``zupt-causal``: the forward filter only;
- lower_back / trunk → ``step-heading``: step-and-heading dead reckoning from initial contacts;
- unknown → ``double-integration``: the thesis baseline, flagged in QC as diverging.

Every result carries a QC dict; where the device cannot support the method (a foot needs
≥ ±8 g and ≥ ±1000 °/s; clipped samples) the position is NaN and QC says why, instead of numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _core
from ..constants import DEFAULT_SENSOR_HEIGHT_M, GRAVITY_M_S2, clipped
from ..errors import KinetrackError
from .methods import POSITION_METHODS, has_drift_compensation, position_method, position_method_for
from .orientation import estimate_orientation

G = GRAVITY_M_S2  # kinetrack.constants
METHODS = tuple(POSITION_METHODS)
HEADING_CONSTRAINTS = ("none", "dominant-direction", "loop-closure")
# What a foot sees in running (literature: peaks of 10–16 g and 15–25 rad/s); below this the
# strapdown integration through swing is not recoverable.
FOOT_MIN_ACC_RANGE_M_S2 = 8 * G
FOOT_MIN_GYR_RANGE_RAD_S = np.deg2rad(1000.0)


@dataclass
class PositionResult:
    time_s: np.ndarray
    pos_m: np.ndarray
    method: str
    qc: dict[str, Any] = field(default_factory=dict)
    quat: np.ndarray | None = None
    stance: np.ndarray | None = None
    step_time_s: np.ndarray | None = None
    step_length_m: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return self.qc.get("status") == "ok"


def method_for(placement: str | None) -> str:
    return position_method_for(placement)


def clipping(x: np.ndarray, range_: float | None) -> float:
    """Fraction of samples with any axis at the rails (`kinetrack.constants.clipped`)."""
    if range_ is None or len(x) == 0:
        return 0.0
    return float(np.mean(clipped(x, range_).any(axis=1)))


def device_qc(
    method: str,
    acc_m_s2: np.ndarray,
    gyr_rad_s: np.ndarray,
    acc_range_m_s2: float | None,
    gyr_range_rad_s: float | None,
) -> list[str]:
    """Reasons the device cannot support `method` (empty when it can)."""
    problems = []
    if position_method(method).needs_foot_ranges:
        if acc_range_m_s2 is not None and acc_range_m_s2 < FOOT_MIN_ACC_RANGE_M_S2:
            problems.append(f"accelerometer range ±{acc_range_m_s2 / G:.2g} g is below the ±8 g a foot needs")
        if gyr_range_rad_s is not None and gyr_range_rad_s < FOOT_MIN_GYR_RANGE_RAD_S:
            problems.append(
                f"gyroscope range ±{np.rad2deg(gyr_range_rad_s):.0f} °/s is below the ±1000 °/s a foot needs"
            )
        for name, x, r in (("accelerometer", acc_m_s2, acc_range_m_s2), ("gyroscope", gyr_rad_s, gyr_range_rad_s)):
            frac = clipping(x, r)
            if frac > 0.001:
                problems.append(f"{name} clipped on {100 * frac:.1f} % of samples")
    return problems


def estimate_position(
    time_s,
    acc_m_s2,
    gyr_rad_s,
    placement: str | None = None,
    *,
    method: str | None = None,
    ic_time_s=None,
    sensor_height_m: float | None = None,
    acc_range_m_s2: float | None = None,
    gyr_range_rad_s: float | None = None,
    heading: str = "none",
    **params: Any,
) -> PositionResult:
    """`heading`: a heading-drift constraint applied to the finished track — "dominant-direction"
    (indoor walks along a 90° grid) or "loop-closure" (the walk ends where it started; its loop
    closure is then zero by construction). The estimated drift rate is reported in QC."""
    if heading not in HEADING_CONSTRAINTS:
        raise KinetrackError(f"unknown heading constraint {heading!r}; known: {', '.join(HEADING_CONSTRAINTS)}")
    res = _estimate(
        time_s,
        acc_m_s2,
        gyr_rad_s,
        placement,
        method,
        ic_time_s,
        sensor_height_m,
        acc_range_m_s2,
        gyr_range_rad_s,
        params,
    )
    if heading != "none" and res.ok:
        _constrain_heading(res, heading)
    return res


def _anchors(res: PositionResult) -> np.ndarray:
    """Instants between which a stride is straight: mid-stance (foot) or step ends (trunk)."""
    if res.stance is not None:
        s = res.stance.astype(np.int8)
        starts = np.flatnonzero(np.diff(s) == 1) + 1
        ends = np.flatnonzero(np.diff(s) == -1) + 1
        if s[0]:
            starts = np.r_[0, starts]
        if s[-1]:
            ends = np.r_[ends, len(s)]
        return res.time_s[(starts + ends - 1) // 2]
    steps = res.step_time_s if res.step_time_s is not None else np.array([])
    return steps[::2]


def _constrain_heading(res: PositionResult, heading: str) -> None:
    if heading == "loop-closure":
        rate, pos = _core.nav_close_loop(res.time_s, res.pos_m)
        res.pos_m = np.asarray(pos)
    else:
        rate = _core.nav_dominant_direction_rate(res.time_s, res.pos_m, _anchors(res))
        if rate is None:
            res.qc["messages"].append("dominant-direction: too few strides along a dominant direction; not applied")
            return
        res.pos_m = np.asarray(_core.nav_rotate_track(res.time_s, res.pos_m, float(res.time_s[0]), rate))
    res.qc["heading_constraint"] = heading
    res.qc["heading_drift_deg_per_min"] = float(np.rad2deg(rate) * 60.0)


def _estimate(
    time_s, acc_m_s2, gyr_rad_s, placement, method, ic_time_s, sensor_height_m, acc_range_m_s2, gyr_range_rad_s, params
) -> PositionResult:
    time_s = np.ascontiguousarray(time_s, dtype=np.float64)
    acc = np.ascontiguousarray(acc_m_s2, dtype=np.float64)
    gyr = np.ascontiguousarray(gyr_rad_s, dtype=np.float64)
    method = method or method_for(placement)
    entry = position_method(method)
    qc: dict[str, Any] = {"method": method, "placement": placement or "unknown", "status": "ok", "messages": []}
    if not has_drift_compensation(placement):
        qc["messages"].append(
            f"placement {placement or 'unknown'!r}: no drift-compensated method applies; position is the "
            "thesis double integration, which diverges within seconds — do not use it as a distance"
        )
        qc["status"] = "baseline-only"
    problems = device_qc(method, acc, gyr, acc_range_m_s2, gyr_range_rad_s)
    if problems:
        qc.update(status="unsupported", messages=qc["messages"] + problems)
        return PositionResult(time_s, np.full((len(time_s), 3), np.nan), method, qc)
    if entry.family in ("stride", "eskf"):
        return _zupt(time_s, acc, gyr, method, qc, params)
    if entry.family == "double-integration":
        # The thesis's own displacement: its attitude filter (fixed variant), acceleration rotated
        # to earth, gravity removed, integrated twice (`nav_double_integrate` does the same on any
        # orientation).
        out = _core.ThesisFilter(variant="fixed").run(time_s, acc, gyr)
        return PositionResult(time_s, np.asarray(out["pos_m"]), method, qc, quat=np.asarray(out["quat"]))
    return _step_heading(time_s, acc, gyr, ic_time_s, sensor_height_m, acc_range_m_s2, qc, params)


def _step_heading(time_s, acc, gyr, ic_time_s, sensor_height_m, acc_range_m_s2, qc, params) -> PositionResult:
    orient = estimate_orientation(time_s, acc, gyr, method="smoother")
    quat = np.asarray(orient["quat"])
    if ic_time_s is None:
        ic = np.asarray(_core.detect_initial_contacts(time_s, acc, gyr, quat), dtype=np.int64)
        ic_time_s = time_s[ic]
        qc["steps_from"] = "kinetrack initial-contact detector"
    else:
        qc["steps_from"] = "given initial contacts"
    if sensor_height_m is None:
        sensor_height_m = DEFAULT_SENSOR_HEIGHT_M
        qc["messages"].append(
            f"sensor height unknown: assumed {DEFAULT_SENSOR_HEIGHT_M} m (step lengths scale with its square root)"
        )
    out = _core.nav_step_heading(
        time_s,
        quat,
        acc,
        np.asarray(ic_time_s, dtype=np.float64),
        sensor_height_m=float(sensor_height_m),
        acc_range_m_s2=acc_range_m_s2,
        **params,
    )
    qc["steps"] = int(len(out["step_length_m"]))
    qc["steps_clipped"] = int(np.count_nonzero(out["clipped"]))
    qc["contact_gaps_taken_as_pauses"] = int(out["skipped_pauses"])
    qc["median_samples_per_step"] = float(np.median(out["n_samples"])) if qc["steps"] else 0.0
    if qc["steps_clipped"]:
        qc["messages"].append(
            f"{qc['steps_clipped']} of {qc['steps']} steps reach the accelerometer range "
            "(their vertical excursion is cut at the heel-strike peak)"
        )
    if qc["steps"] == 0:
        qc.update(status="unsupported", messages=qc["messages"] + ["no steps found: no walking to dead-reckon"])
    return PositionResult(
        time_s,
        np.asarray(out["pos_m"]),
        "step-heading",
        qc,
        quat=quat,
        step_time_s=np.asarray(out["step_end_s"]),
        step_length_m=np.asarray(out["step_length_m"]),
    )


def _zupt(time_s, acc, gyr, method, qc, params) -> PositionResult:
    det_keys = {
        "window_s",
        "sigma_acc_m_s2",
        "sigma_gyr_rad_s",
        "context_s",
        "alpha",
        "floor",
        "ceiling",
        "min_stance_s",
        "max_range",
    }
    det = {k: v for k, v in params.items() if k in det_keys}
    nav = {k: v for k, v in params.items() if k not in det_keys}
    entry = position_method(method)
    if entry.family == "stride":
        try:
            out = _core.nav_foot(time_s, acc, gyr, detector=det, stride=nav)
        except _core.CoreError as e:
            if "no stance" not in str(e):
                raise
            out = None
    else:
        out = _core.nav_detect_stance(time_s, acc, gyr, **det)
    stance = np.asarray(out["stance"]) if out is not None else np.zeros(len(time_s), dtype=bool)
    if not stance.any():
        qc.update(status="unsupported", messages=qc["messages"] + ["no stance phase detected: not a foot-mounted walk"])
        return PositionResult(time_s, np.full((len(time_s), 3), np.nan), method, qc, stance=stance)
    if entry.family == "eskf":
        out = _core.nav_zupt(time_s, acc, gyr, stance, out["still"], smooth=entry.smooth, **nav)
    else:
        # Before the first and after the last stance the foot is integrated as still: a trial cut
        # mid-stride loses that stride's distance. Longer than a stance's detection edge: say so.
        for end, where in (("start", "before the first"), ("end", "after the last")):
            gap_s = qc[f"unanchored_{end}_s"] = float(out[f"unanchored_{end}_s"])
            if gap_s > 0.1:
                qc["messages"].append(
                    f"{gap_s:.2f} s {where} stance taken as standing still: the trial "
                    f"{end}s mid-stride and that stride's distance is missing"
                )
    qc["stance_fraction"] = float(stance.mean())
    return PositionResult(time_s, out["pos_m"], method, qc, quat=out["quat"], stance=stance)
