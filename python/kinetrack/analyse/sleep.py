"""Sleep of a recording: per night the sleep period (bedtime to wake, time in bed) and the sleep
and wake within it, and the rest-activity rhythm (IS, IV, RA, L5, M10). The algorithms are the
Rust core's (`analyse::sleep`: the lying rule for trunk-worn sensors, HDCZA for wrist-worn
ones, sustained inactivity within the period); this module lays the epoch grid, turns the
activity analysis's posture epochs into per-epoch lying, and converts positions to seconds.

Windows (usually noon to noon, local time) are given in device seconds by the caller, so the
clock (zone, DST) stays with whoever knows it."""

from __future__ import annotations

import numpy as np

from .. import _core
from ..errors import KinetrackError

SLEEP_EPOCH_S = 5.0
WRIST_PLACEMENTS = ("wrist", "left_wrist", "right_wrist")

# name -> (unit, definition), for the report's data dictionary and the exports.
NIGHT_DICTIONARY: dict[str, tuple[str, str]] = {
    "night": ("1", "night index (the noon-to-noon window it starts in)"),
    "bedtime": ("local time", "start of the sleep period time window (time in bed)"),
    "wake": ("local time", "end of the sleep period time window"),
    "time_in_bed_h": ("h", "wake − bedtime"),
    "total_sleep_h": ("h", "sleep within the period: still epochs in runs ≥ 5 min (van Hees 2015)"),
    "efficiency_pct": ("%", "total sleep / time in bed"),
    "sleep_latency_min": ("min", "from bedtime to the first sleep epoch"),
    "waso_min": ("min", "wake after sleep onset: wake between the first and last sleep epoch"),
    "awakenings": ("1", "wake runs between the first and last sleep epoch"),
    "method": (
        "",
        "lying (trunk: lying ≥ 30 min, gaps < 60 min merged, longest block) or HDCZA "
        "(wrist: van Hees 2018, 10th percentile × 15 of the 5-min median angle-z change, 0.13–0.50°)",
    ),
}
RHYTHM_DICTIONARY: dict[str, tuple[str, str]] = {
    "IS": ("1", "interdaily stability (Witting 1990) of hourly mean ENMO, 0–1"),
    "IV": ("1", "intradaily variability of hourly mean ENMO, 0–2"),
    "RA": ("1", "relative amplitude (M10 − L5) / (M10 + L5) of the mean daily profile"),
    "L5_mg": ("mg", "mean ENMO of the least active 5 h of the mean daily profile"),
    "L5_start_h": ("h", "start of L5, hours after local midnight"),
    "M10_mg": ("mg", "mean ENMO of the most active 10 h of the mean daily profile"),
    "M10_start_h": ("h", "start of M10, hours after local midnight"),
}


def is_wrist(placement: str | None) -> bool:
    return bool(placement) and "wrist" in str(placement)


def lying_per_epoch(posture: dict, origin_s: float, n_epochs: int, epoch_s: float = SLEEP_EPOCH_S) -> np.ndarray:
    """1 where most of an epoch's worn posture epochs are lying, 0 where they are not, NaN
    where there are none (no samples, non-wear)."""
    k = np.floor((np.asarray(posture["start_s"]) - origin_s) / epoch_s).astype(np.int64)
    worn = ~np.asarray(posture["nonwear"], bool)
    ok = (k >= 0) & (k < n_epochs) & worn
    n = np.bincount(k[ok], minlength=n_epochs)[:n_epochs].astype(float)
    ly = np.bincount(k[ok], weights=(np.asarray(posture["posture"])[ok] == 0).astype(float), minlength=n_epochs)
    out = np.full(n_epochs, np.nan)
    has = n > 0
    out[has] = (ly[:n_epochs][has] / n[has] >= 0.5).astype(float)
    return out


def nights(
    time_s,
    acc_m_s2,
    windows_s: list[tuple[float, float]],
    posture: dict | None = None,
    placement: str | None = None,
    **params,
) -> list[dict]:
    """The night of each window (device seconds [from, to)) that has a sleep period. Trunk
    sensors need the activity analysis's `posture` epochs (the lying rule); wrist placements
    use HDCZA on the samples alone. Each night: window, bedtime_s / wake_s (device seconds),
    time_in_bed_s, total_sleep_s, efficiency, sleep_latency_s, waso_s, awakenings,
    threshold_deg, method."""
    if not windows_s:
        return []
    t = np.asarray(time_s, float)
    acc = np.asarray(acc_m_s2, float)
    epoch_s = float(params.get("epoch_s", SLEEP_EPOCH_S))
    origin = float(windows_s[0][0])
    bounds = [(int(round((a - origin) / epoch_s)), int(round((b - origin) / epoch_s))) for a, b in windows_s]
    if any(b < a for a, b in bounds):
        raise KinetrackError("sleep windows must not end before they start")
    n = max(b for _, b in bounds)
    ang = _core.sleep_epoch_angles(t, acc, origin, epoch_s, n)
    wrist = is_wrist(placement)
    if not wrist and posture is None:
        raise KinetrackError(f"sleep of a {placement or 'trunk'}-worn sensor needs the posture epochs")
    if wrist:
        out = _core.sleep_nights(ang["angle_z_deg"], bounds, **params)
    else:
        lying = lying_per_epoch(posture, origin, n, epoch_s)
        out = _core.sleep_nights(ang["angle_z_deg"], bounds, gravity=ang["gravity"], lying=lying, **params)
    has = np.flatnonzero(np.isfinite(ang["angle_z_deg"]))
    first_s, last_s = (origin + epoch_s * has[0], origin + epoch_s * (has[-1] + 1)) if len(has) else (0.0, 0.0)
    for night in out:
        night["bedtime_s"] += origin
        night["wake_s"] += origin
        night["method"] = "HDCZA" if wrist else "lying"
        # A period that touches the start or end of the data was cut by it (not a whole night).
        night["complete"] = bool(night["bedtime_s"] > first_s + epoch_s and night["wake_s"] < last_s - epoch_s)
    return out


def rest_activity(hourly_mg: np.ndarray) -> dict:
    """IS, IV, RA, L5, M10 of hourly values starting at a local midnight (NaN = not worn);
    NaN figures when there are fewer than two days of values."""
    try:
        r = _core.rest_activity(np.asarray(hourly_mg, float), 24)
    except ValueError:
        return {k: float("nan") for k in RHYTHM_DICTIONARY}
    return {
        "IS": r["is"],
        "IV": r["iv"],
        "RA": r["ra"],
        "L5_mg": r["l5"],
        "L5_start_h": r["l5_start_h"],
        "M10_mg": r["m10"],
        "M10_start_h": r["m10_start_h"],
    }
