"""Scoring initial contacts and bouts against a reference, identically for every method, by the
reference's own definitions (Mobilise-D / INDIP, as parsed by mobgap):

- initial contacts: one-to-one matching within a tolerance (F1) over the whole trial;
- steps: the reference counts the contacts of its walking bouts, and a bout runs from the first
  to the last contact of its complete strides, and the terminal contact of a walk, the one
  after which the walker stands, is never a reference contact (in all 16 reference bouts of the
  mobgap lab trials the walk has one more contact, at its step period, after the bout's end;
  our reading: that foot never lifts off again, so its stride is not complete). So a method's
  step count is the contacts of its own Mobilise-D bouts (≥ 4 strides, breaks < 3 s) without
  each bout's terminal contact, against all reference contacts; contacts outside the method's
  bouts are not steps, as they are not in the reference's;
- cadence per reference bout: the reference's `Cadence` is the mean over its strides of
  120 / stride duration (checked on the reference's own contacts: equal to 0.01 spm on 5 of the
  8 healthy bouts, within 1.6 spm on all; 60 / median step time is off by up to 7.9 %), so a method's bout cadence is the same mean over the strides (contact i to i + 2)
  of its contacts inside the bout."""

from __future__ import annotations

import numpy as np

TOLERANCE_S = 0.25


def match_count(detected_s: np.ndarray, reference_s: np.ndarray, tol_s: float = TOLERANCE_S) -> int:
    """Pairs (detected, reference) within tol, each used once, closest pairs first."""
    if len(detected_s) == 0 or len(reference_s) == 0:
        return 0
    d = np.abs(np.asarray(detected_s)[:, None] - np.asarray(reference_s)[None, :])
    pairs = np.argwhere(d <= tol_s)
    order = np.argsort(d[pairs[:, 0], pairs[:, 1]], kind="stable")
    used_d, used_r, n = set(), set(), 0
    for i, j in pairs[order]:
        if i not in used_d and j not in used_r:
            used_d.add(i)
            used_r.add(j)
            n += 1
    return n


def ic_f1(detected_s, reference_s, tol_s: float = TOLERANCE_S) -> float:
    tp = match_count(np.asarray(detected_s), np.asarray(reference_s), tol_s)
    total = len(detected_s) + len(reference_s)
    return 2.0 * tp / total if total else 1.0


def step_count_error_pct(detected_s, reference_s) -> float:
    """|count − reference count| / reference count, % (the counts as given)."""
    return 100.0 * abs(len(detected_s) - len(reference_s)) / len(reference_s)


def bout_steps_s(detected_s, max_break_s: float = 3.0, min_strides: int = 4) -> np.ndarray:
    """The contacts that are steps by the reference's definition: those of the Mobilise-D
    walking bouts (core `walking_bouts`) without each bout's terminal contact."""
    from .. import _core

    d = np.sort(np.asarray(detected_s, dtype=np.float64))
    if len(d) == 0:
        return d
    b = _core.walking_bouts(d, max_break_s=max_break_s, min_strides=min_strides)
    keep = [d[f:l] for f, l in zip(b["first_ic"], b["last_ic"])]
    return np.concatenate(keep) if keep else np.zeros(0)


def bout_cadence_spm(detected_s, start_s: float, end_s: float, tol_s: float = TOLERANCE_S) -> float:
    """Cadence (steps/min) of the contacts inside a bout, as the reference defines it: the mean
    over strides (contact i to i + 2) of 120 / stride duration; NaN with fewer than three
    contacts."""
    from .. import _core

    d = np.sort(np.asarray(detected_s, dtype=np.float64))
    inside = d[(d >= start_s - tol_s) & (d <= end_s + tol_s)]
    if len(inside) < 3:
        return float("nan")
    # The core's bout cadence over these contacts as one bout (no break splits it, one stride
    # suffices): the same definition the product reports.
    b = _core.walking_bouts(inside, max_break_s=float(inside[-1] - inside[0]) + 1.0, min_strides=1)
    return float(b["cadence_spm"][0])


def cadence_errors_pct(detected_s, bout_start_s, bout_end_s, ref_cadence_spm) -> np.ndarray:
    """Absolute relative cadence error per reference bout, %; NaN for a bout with no cadence
    (too few contacts found: not found). `cadence_mare_pct` counts those as 100 %."""
    out = []
    for s, e, c in zip(bout_start_s, bout_end_s, ref_cadence_spm):
        est = bout_cadence_spm(detected_s, s, e)
        out.append(float("nan") if not np.isfinite(est) else 100.0 * abs(est - c) / c)
    return np.asarray(out, dtype=np.float64)


def cadence_mare_pct(errors_pct) -> float:
    """Mean over all reference bouts, a bout not found counting as 100 %."""
    e = np.asarray(errors_pct, dtype=np.float64)
    return float(np.mean(np.where(np.isfinite(e), e, 100.0))) if len(e) else float("nan")


def per_bout_mean(time_s, values, bout_start_s, bout_end_s) -> np.ndarray:
    """Mean of a per-time series (e.g. a peer's per-second stride length) over each bout's
    [start, end]; NaN for a bout without a finite value inside."""
    t = np.asarray(time_s, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    out = []
    for s, e in zip(bout_start_s, bout_end_s):
        m = (t >= s) & (t <= e) & np.isfinite(v)
        out.append(float(np.mean(v[m])) if m.any() else float("nan"))
    return np.asarray(out, dtype=np.float64)


def bout_mae(estimate, reference) -> tuple[float, float]:
    """(mean absolute error over the bouts where both are finite, fraction of the reference's
    finite bouts that have an estimate) — Mobilise-D reports stride length and walking speed
    per walking bout, on the bouts a method found."""
    est = np.asarray(estimate, dtype=np.float64)
    ref = np.asarray(reference, dtype=np.float64)
    has_ref = np.isfinite(ref)
    both = has_ref & np.isfinite(est)
    mae = float(np.mean(np.abs(est[both] - ref[both]))) if both.any() else float("nan")
    return mae, float(both.sum() / has_ref.sum()) if has_ref.any() else float("nan")
