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
from ..estimate.methods import is_wrist  # the placement registry

SLEEP_EPOCH_S = 5.0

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


class SleepEpochs:
    """The sleep method's per-epoch input (median angle-z, mean gravity direction) computed
    block by block, so a streaming session need not keep the samples: epochs lie on
    `k · epoch_s` of device time; the open epoch's samples wait for the next block (so any
    chunking gives the same epochs as one call). State: plain arrays (`get_state`)."""

    def __init__(self, epoch_s: float = SLEEP_EPOCH_S) -> None:
        self.epoch_s = float(epoch_s)
        self._tail_t = np.zeros(0)
        self._tail_a = np.zeros((0, 3))
        self._k: list[np.ndarray] = []
        self._z: list[np.ndarray] = []
        self._g: list[np.ndarray] = []

    def add(self, time_s, acc_m_s2) -> None:
        t = np.concatenate([self._tail_t, np.asarray(time_s, float)])
        a = np.concatenate([self._tail_a, np.asarray(acc_m_s2, float).reshape(-1, 3)])
        if len(t) == 0:
            return
        last = np.floor(t[-1] / self.epoch_s)
        done = int(np.searchsorted(t, last * self.epoch_s, side="left"))
        self._emit(t[:done], a[:done])
        self._tail_t, self._tail_a = t[done:], a[done:]

    def _emit(self, t: np.ndarray, a: np.ndarray) -> None:
        if len(t) == 0:
            return
        k0 = int(np.floor(t[0] / self.epoch_s))
        n = int(np.floor(t[-1] / self.epoch_s)) - k0 + 1
        ang = _core.sleep_epoch_angles(t, a, k0 * self.epoch_s, self.epoch_s, n)
        has = np.isfinite(ang["angle_z_deg"])
        self._k.append(np.arange(k0, k0 + n)[has])
        self._z.append(ang["angle_z_deg"][has])
        self._g.append(ang["gravity"][has])

    def finish(self) -> dict[str, np.ndarray]:
        """{index, angle_z_deg, gravity} of every epoch with samples (the open one included)."""
        self._emit(self._tail_t, self._tail_a)
        self._tail_t, self._tail_a = np.zeros(0), np.zeros((0, 3))
        return self.epochs()

    def epochs(self) -> dict[str, np.ndarray]:
        cat = lambda x, shape: np.concatenate(x) if x else np.zeros(shape)  # noqa: E731
        return {
            "epoch_s": np.array(self.epoch_s),
            "index": cat(self._k, (0,)).astype(np.int64),
            "angle_z_deg": cat(self._z, (0,)),
            "gravity": cat(self._g, (0, 3)),
        }

    def get_state(self) -> dict[str, np.ndarray]:
        return {**self.epochs(), "tail_t": self._tail_t.copy(), "tail_a": self._tail_a.copy()}

    def set_state(self, state) -> None:
        if float(state["epoch_s"]) != self.epoch_s:
            raise KinetrackError(f"sleep epoch state is for {float(state['epoch_s'])}-s epochs, not {self.epoch_s}")
        self._k, self._z, self._g = (
            [np.asarray(state["index"])],
            [np.asarray(state["angle_z_deg"])],
            [np.asarray(state["gravity"]).reshape(-1, 3)],
        )
        self._tail_t = np.asarray(state["tail_t"], float)
        self._tail_a = np.asarray(state["tail_a"], float).reshape(-1, 3)


def sleep_epochs(time_s, acc_m_s2, epoch_s: float = SLEEP_EPOCH_S) -> dict[str, np.ndarray]:
    """SleepEpochs of a whole recording in one call."""
    s = SleepEpochs(epoch_s)
    s.add(time_s, acc_m_s2)
    return s.finish()


def nights(
    time_s,
    acc_m_s2,
    windows_s: list[tuple[float, float]],
    posture: dict | None = None,
    placement: str | None = None,
    **params,
) -> list[dict]:
    """`nights_from_epochs` of the samples (see there)."""
    epoch_s = float(params.get("epoch_s", SLEEP_EPOCH_S))
    return nights_from_epochs(sleep_epochs(time_s, acc_m_s2, epoch_s), windows_s, posture, placement, **params)


def nights_from_epochs(
    epochs: dict,
    windows_s: list[tuple[float, float]],
    posture: dict | None = None,
    placement: str | None = None,
    **params,
) -> list[dict]:
    """The night of each window (device seconds [from, to), rounded to the epoch grid) that
    has a sleep period. Trunk sensors need the activity analysis's `posture` epochs (the lying
    rule); wrist placements use HDCZA on the epochs alone. Each night: window, bedtime_s /
    wake_s (device seconds), time_in_bed_s, total_sleep_s, efficiency, sleep_latency_s,
    waso_s, awakenings, threshold_deg, method, complete (False when the data cut it)."""
    if not windows_s:
        return []
    epoch_s = float(epochs["epoch_s"])
    params = {**params, "epoch_s": epoch_s}
    k0 = int(np.floor(windows_s[0][0] / epoch_s))
    origin = k0 * epoch_s
    bounds = [(int(round((a - origin) / epoch_s)), int(round((b - origin) / epoch_s))) for a, b in windows_s]
    if any(b < a or a < 0 for a, b in bounds):
        raise KinetrackError("sleep windows must be in time order and not end before they start")
    n = max(b for _, b in bounds)
    pos = np.asarray(epochs["index"], np.int64) - k0
    ok = (pos >= 0) & (pos < n)
    az = np.full(n, np.nan)
    grav = np.full((n, 3), np.nan)
    az[pos[ok]] = np.asarray(epochs["angle_z_deg"])[ok]
    grav[pos[ok]] = np.asarray(epochs["gravity"]).reshape(-1, 3)[ok]
    wrist = is_wrist(placement)
    if not wrist and posture is None:
        raise KinetrackError(f"sleep of a {placement or 'trunk'}-worn sensor needs the posture epochs")
    if wrist:
        out = _core.sleep_nights(az, bounds, **params)
    else:
        lying = lying_per_epoch(posture, origin, n, epoch_s)
        out = _core.sleep_nights(az, bounds, gravity=grav, lying=lying, **params)
    has = np.flatnonzero(np.isfinite(az))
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
