"""Ground truth for comparison: from a simulation in memory or the emulator's `--truth DIR`, matched
to the recorded samples by device tick (frames lost on the link simply have no partner), and the
orientation error of an estimate against it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError, KinetrackError

# A clock that never wraps (a sample index: wt901) is matched modulo this: beyond any recording.
NO_WRAP_MODULUS = 1 << 62


def tick_modulus(wire_format: str | None) -> int:
    """The device tick's wrap modulus of a wire format (its registry entry's clock width).
    Each format's clock wraps at its own width: recorded ticks are unwrapped with it, so frames
    further apart than one wrap of a narrower modulus (65.5 ms of imu28's µs clock) still
    match. A format whose tick is the sample index (wt901) assumes the recording starts at the
    device's first sample."""
    from ..formats import wire_format as by_name

    return by_name(wire_format).tick_modulus or NO_WRAP_MODULUS


@dataclass
class Truth:
    """True orientation at the device's packet instants (sensor→ENU, [w, x, y, z])."""

    time_s: np.ndarray  # (M,)
    quat: np.ndarray  # (M, 4)
    tick: np.ndarray | None = None  # (M,) wrapped device ticks as sent, when known
    labels: np.ndarray | None = None
    data: np.ndarray | None = None  # (M, 9) the packets' counts, to check a recording is of it
    tick_modulus: int = 1 << 16  # wrap of `tick` (see `tick_modulus`)

    def __len__(self) -> int:
        return int(self.time_s.shape[0])


def truth_from_stream(stream: Any) -> Truth:
    """Truth of a `kinetrack.sim.DeviceStream`, sample for sample."""
    t = stream.truth
    return Truth(
        time_s=np.asarray(stream.time_s, dtype=np.float64),
        quat=np.asarray(t["quat"], dtype=np.float64),
        tick=np.asarray(stream.ticks).astype(np.int64),
        labels=np.asarray(t["labels"]) if "labels" in t else None,
        data=np.asarray(stream.data) if getattr(stream, "data", None) is not None else None,
        tick_modulus=tick_modulus(getattr(stream, "wire_format", None)),
    )


def load_truth(path: str | Path) -> Truth:
    """Truth written by `DeviceStream.save_truth` / `kinetrack emulate --truth DIR` (the DIR, its
    `truth.npz`, or a saved stem)."""
    from ..sim import load_truth as sim_load_truth

    path = Path(path)
    if not path.exists() and not path.with_suffix(".npz").exists():
        raise FormatError(f"{path}: no such truth file or directory")
    if path.is_dir() and (path / "truth.npz").is_file():
        path = path / "truth.npz"  # the emulator's --truth DIR layout
    saved = sim_load_truth(path)
    if "quat" not in saved.truth:
        raise FormatError(f"{path}: the truth holds no orientation ('quat')")
    return truth_from_stream(saved)


def match_by_tick(truth: Truth, tick: np.ndarray | None, time_s: np.ndarray) -> np.ndarray:
    """For each recorded sample, the index of its truth sample, or −1 where it has none.

    Ticks identify a packet exactly; the recorder may have started late or lost frames, so the
    first recorded tick is located in the truth and the rest follow by unwrapped tick (unwrapped
    modulo `truth.tick_modulus`, the truth's wire format's clock width). Without
    ticks, samples are matched by time (nearest within half a tick)."""
    n = np.asarray(time_s).shape[0]
    idx = np.full(n, -1, dtype=np.int64)
    if n == 0 or len(truth) == 0:
        return idx
    if tick is not None and truth.tick is not None:
        m = int(truth.tick_modulus)
        rec = _unwrap(np.asarray(tick, dtype=np.int64), m)
        ref = _unwrap(np.asarray(truth.tick, dtype=np.int64), m)
        starts = np.flatnonzero(np.mod(ref, m) == rec[0] % m)
        if starts.size == 0:
            return idx
        shifted = rec - rec[0] + ref[starts[0]]
        pos = np.clip(np.searchsorted(ref, shifted), 0, len(ref) - 1)
        hit = ref[pos] == shifted
        idx[hit] = pos[hit]
        return idx
    ref_t = truth.time_s
    pos = np.clip(np.searchsorted(ref_t, time_s), 1, len(ref_t) - 1)
    nearer = np.where(np.abs(ref_t[pos - 1] - time_s) <= np.abs(ref_t[pos] - time_s), pos - 1, pos)
    hit = np.abs(ref_t[nearer] - time_s) <= 0.5 / 512.0
    idx[hit] = nearer[hit]
    return idx


def _unwrap(tick: np.ndarray, modulus: int) -> np.ndarray:
    steps = np.mod(np.diff(tick), modulus)
    return tick[0] + np.r_[0, np.cumsum(steps)]


# A recording of the truth's stream matches it almost everywhere (bit flips, lost frames aside);
# truth of another scenario or seed matches by chance at best.
MIN_MATCHED = 0.5


def aligned_truth_quat(
    truth: Truth, tick: np.ndarray | None, time_s: np.ndarray, raw: np.ndarray | None = None
) -> np.ndarray:
    """Truth quaternion per recorded sample, NaN rows where no truth matches.

    With the recorded counts `raw` (N, 9), the match is checked: truth written for a different
    run is refused rather than compared."""
    idx = match_by_tick(truth, tick, time_s)
    n = idx.shape[0]
    ok = idx >= 0
    if n and ok.mean() < MIN_MATCHED:
        raise FormatError(
            f"the truth does not belong to this recording: only {int(ok.sum())} of {n} recorded frames "
            "have a truth packet with their tick"
        )
    if raw is not None and truth.data is not None and ok.any():
        agree = np.all(np.asarray(raw)[ok] == truth.data[idx[ok]], axis=1)
        if agree.mean() < MIN_MATCHED:
            raise FormatError(
                f"the truth does not belong to this recording: only {int(agree.sum())} of {int(ok.sum())} "
                "frames matched by tick carry the truth's counts"
            )
    out = np.full((n, 4), np.nan)
    out[ok] = truth.quat[idx[ok]]
    return out


def inclination_error_rad(quat_est: np.ndarray, quat_ref: np.ndarray) -> np.ndarray:
    """Inclination error per sample (NaN where the reference is NaN).

    The core's `orientation_errors` implements BROAD's definition (2·acos√(e_w²+e_z²) with
    e = q_est ⊗ q_ref*), which equals the angle between the two "down" vectors in the sensor frame.
    """
    from .. import _core

    quat_est = np.asarray(quat_est, dtype=np.float64)
    quat_ref = np.asarray(quat_ref, dtype=np.float64)
    if quat_est.shape != quat_ref.shape:
        raise KinetrackError(f"estimate has shape {quat_est.shape} but truth has {quat_ref.shape}")
    ok = np.all(np.isfinite(quat_ref), axis=1)
    out = np.full(quat_est.shape[0], np.nan)
    if not ok.any():
        return out
    out[ok] = np.asarray(_core.orientation_errors(quat_est[ok], quat_ref[ok])["inclination_rad"])
    return out


def error_stats_deg(err_rad: np.ndarray) -> dict[str, float]:
    """RMSE and max of an error series in degrees, over the samples that have truth."""
    e = np.degrees(np.asarray(err_rad, dtype=np.float64))
    e = e[np.isfinite(e)]
    if e.size == 0:
        return {"samples": 0}
    return {
        "samples": int(e.size),
        "rmse_deg": float(np.sqrt(np.mean(e**2))),
        "max_deg": float(e.max()),
        "mean_deg": float(e.mean()),
    }
