"""Scoring initial contacts and bouts against a reference, identically for every method:
one-to-one matching within a tolerance (F1), step count over the trial, cadence per
reference bout from the detected contacts inside it."""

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
    return 100.0 * abs(len(detected_s) - len(reference_s)) / len(reference_s)


def bout_cadence_spm(detected_s, start_s: float, end_s: float, tol_s: float = TOLERANCE_S) -> float:
    """Cadence (steps/min) from the contacts inside a bout: 60 / median step time (robust to
    one missed or extra contact, the same rule for every method); NaN with fewer than three
    contacts."""
    d = np.asarray(detected_s)
    inside = d[(d >= start_s - tol_s) & (d <= end_s + tol_s)]
    if len(inside) < 3:
        return float("nan")
    return 60.0 / float(np.median(np.diff(inside)))


def cadence_errors_pct(detected_s, bout_start_s, bout_end_s, ref_cadence_spm) -> np.ndarray:
    """Absolute relative cadence error per reference bout, %; a bout with no cadence (too few
    contacts found) counts as 100 %."""
    out = []
    for s, e, c in zip(bout_start_s, bout_end_s, ref_cadence_spm):
        est = bout_cadence_spm(detected_s, s, e)
        out.append(100.0 if not np.isfinite(est) else 100.0 * abs(est - c) / c)
    return np.asarray(out)
