"""Leave-subjects-out figures of the initial-contact detector for `kinetrack bench gait`: a
small grid over the detector's thresholds (`GRID`, round values around the shipped ones),
each setting scored per subject on IC F1 and step count, the setting chosen on the other
subjects (minimax: best on the worst of them) scored on the held-out one, beside the shipped
default. Scoring is `evaluation.gait_scoring`, as for the rest of the bench."""

from __future__ import annotations

import itertools

import numpy as np

from ..analyse import gait
from ..evaluation import gait_scoring as gait_eval

# Round values around the shipped thresholds: contact prominence (m/s²), the shortest run of
# contacts that is gait, the step-interval ratio that hides a missed contact, and the low-pass
# corner (Hz) of the vertical acceleration.
GRID = {
    "min_prominence_m_s2": (0.5, 0.6, 0.7, 0.8, 1.0),
    "min_contacts_in_run": (4, 6, 8),
    "gap_fill_ratio": (1.5, 1.7, 1.9),
    "cutoff_hz": (2.5, 3.0, 3.5),
}
# Issue 16's goals, the scales of the selection score: step count within 2 %, IC F1 ≥ 0.6.
STEP_GOAL_PCT = 2.0
F1_GOAL = 0.6


def settings() -> list[dict]:
    return [dict(zip(GRID, v)) for v in itertools.product(*GRID.values())]


def subject_figures(trials: list[dict], quats: list[np.ndarray], params: dict) -> dict[str, float]:
    """Pooled IC F1, mean per-trial step-count error and found-bout cadence MARE of one
    subject's trials under detector `params`."""
    dets = [
        tr["time_s"][gait.initial_contacts(tr["time_s"], tr["acc_m_s2"], tr["gyr_rad_s"], q, **params)]
        for tr, q in zip(trials, quats)
    ]
    return figures_of(trials, dets)


def figures_of(trials: list[dict], dets: list[np.ndarray]) -> dict[str, float]:
    """Pooled IC F1, mean per-trial step-count error and found-bout cadence MARE of detected
    contacts `dets` (one array per trial)."""
    tp = n_det = n_ref = 0
    steps, cad = [], []
    for tr, det in zip(trials, dets):
        ref = tr["ref_ic_time_s"]
        tp += gait_eval.match_count(det, ref)
        n_det += len(det)
        n_ref += len(ref)
        steps.append(gait_eval.step_count_error_pct(gait_eval.bout_steps_s(det), ref))
        cad += list(
            gait_eval.cadence_errors_pct(det, tr["ref_bout_start_s"], tr["ref_bout_end_s"], tr["ref_bout_cadence_spm"])
        )
    c = np.asarray(cad)
    return {
        "ic_f1": 2.0 * tp / (n_det + n_ref) if n_det + n_ref else 1.0,
        "step_count_error_pct": float(np.mean(steps)),
        "cadence_mare_found_bouts_pct": float(np.nanmean(c)) if np.isfinite(c).any() else float("nan"),
    }


def per_subject_records(trials: list[dict], dets: dict[str, list[np.ndarray]], suffix: str = "") -> list[dict]:
    """`figures_of` per subject for every method (`dets`: method → contacts per trial), records
    with `trial = "subject:<id>"`, so the peer stands beside kinetrack per subject."""
    out = []
    for s in sorted({t["subject"] for t in trials}):
        idx = [i for i, t in enumerate(trials) if t["subject"] == s]
        for m, d in dets.items():
            f = figures_of([trials[i] for i in idx], [d[i] for i in idx])
            for k, v in f.items():
                out.append(
                    {
                        "dataset": trials[0]["dataset"],
                        "trial": f"subject:{s}",
                        "method": m + suffix,
                        "metric": k,
                        "value": float(v),
                        "unit": "1" if k == "ic_f1" else "%",
                    }
                )
    return out


def score(fig: dict[str, float]) -> float:
    """The larger of the step-count error and the F1 shortfall, each over its goal."""
    return max(fig["step_count_error_pct"] / STEP_GOAL_PCT, (1.0 - fig["ic_f1"]) / (1.0 - F1_GOAL))


def choose(figs: list[dict[str, dict[str, float]]], shipped: dict[str, dict[str, float]], folds: list[str]) -> int:
    """Index of the grid setting chosen on `folds` (keys of each figure dict: subject × device):
    the cadence advantage is kept as a constraint — found-bout cadence MARE no worse than the
    shipped detector's worst on these folds — and among those the least worst `score`
    (minimax); ties go to the shipped setting, then to the first."""
    cap = max(shipped[f]["cadence_mare_found_bouts_pct"] for f in folds) + 1e-9
    grid = settings()
    ok = [i for i, f in enumerate(figs) if all(f[k]["cadence_mare_found_bouts_pct"] <= cap for k in folds)]
    worst = {i: max(score(figs[i][k]) for k in folds) for i in ok}
    best = min(worst.values())
    tied = [i for i in ok if worst[i] <= best + 1e-12]
    default = {k: v for k, v in _core_ic_defaults().items() if k in GRID}
    return next((i for i in tied if grid[i] == default), tied[0])


def _core_ic_defaults() -> dict:
    from .. import _core

    return _core.ic_default_params()


def ic_cv_records(conditions: dict[str, tuple[list[dict], list[np.ndarray]]]) -> list[dict]:
    """Per subject: the shipped detector's figures on every device condition (`*_in_sample`:
    its thresholds were chosen on these trials) and those of the grid setting chosen on the
    other subjects (`*_held_out`, `choose` over their trials on every condition), with the
    chosen setting as records. `conditions`: name → (trials, orientations), e.g. the full-rate
    trials and the same reduced to the thesis device — one setting must serve both."""
    first = next(iter(conditions.values()))[0]
    subjects = sorted({t["subject"] for t in first})

    def sel(trials, quats, s):
        return [t for t in trials if t["subject"] == s], [q for t, q in zip(trials, quats) if t["subject"] == s]

    folds = [(c, s) for c in conditions for s in subjects]
    grid = settings()
    figs = [{(c, s): subject_figures(*sel(*conditions[c], s), p) for c, s in folds} for p in grid]
    shipped = {(c, s): subject_figures(*sel(*conditions[c], s), {}) for c, s in folds}
    ds = first[0]["dataset"] if len({t["dataset"] for t in first}) == 1 else "mixed"
    out = []
    for s in subjects:
        train = [f for f in folds if f[1] != s]
        if not train:
            continue
        i = choose(figs, shipped, train)
        for c in conditions:
            rec = lambda m, v, u: {  # noqa: E731
                "dataset": ds,
                "trial": f"subject:{s}",
                "method": "kinetrack" + ("" if c == "full" else f"+{c}"),
                "metric": m,
                "value": float(v),
                "unit": u,
            }
            for m, u in (("ic_f1", "1"), ("step_count_error_pct", "%"), ("cadence_mare_found_bouts_pct", "%")):
                out.append(rec(f"{m}_in_sample", shipped[(c, s)][m], u))
                out.append(rec(f"{m}_held_out", figs[i][(c, s)][m], u))
            for k, v in grid[i].items():
                out.append(rec(f"ic_held_out_{k}", v, {"min_prominence_m_s2": "m/s²", "cutoff_hz": "Hz"}.get(k, "1")))
    i_all = choose(figs, shipped, folds)
    for k, v in grid[i_all].items():
        out.append(
            {
                "dataset": ds,
                "trial": "all",
                "method": "kinetrack",
                "metric": f"ic_chosen_{k}",
                "value": float(v),
                "unit": "1",
            }
        )
    return out


def print_ic_cv(records: list[dict]) -> None:
    subj = [r for r in records if r["trial"].startswith("subject:") and r["metric"] == "ic_f1"]
    if subj:
        print(f"\n{'initial contacts per subject':<38}{'subject':<10}{'ic_f1':>7}{'steps %':>9}{'cad found %':>12}")
        for m, t in sorted({(r["method"], r["trial"]) for r in subj}):
            v = {r["metric"]: r["value"] for r in records if r["method"] == m and r["trial"] == t}
            print(
                f"{m:<38}{t.removeprefix('subject:'):<10}{v['ic_f1']:>7.3f}{v['step_count_error_pct']:>9.1f}"
                f"{v['cadence_mare_found_bouts_pct']:>12.1f}"
            )
    rows = [
        r for r in records if r["trial"].startswith("subject:") and r["metric"].endswith(("_in_sample", "_held_out"))
    ]
    rows += [r for r in records if r["metric"].startswith("ic_held_out_")]
    if not rows:
        return
    print(
        f"\n{'initial contacts, leave-subjects-out':<38}{'subject':<10}{'F1 in':>7}{'F1 out':>7}{'st% in':>8}{'st% out':>8}"
        f"{'cad in':>8}{'cad out':>8}  setting chosen on the other subjects"
    )
    for m, t in sorted({(r["method"], r["trial"]) for r in rows}):
        v = {r["metric"]: r["value"] for r in rows if r["method"] == m and r["trial"] == t}
        chosen = {k.removeprefix("ic_held_out_"): v[k] for k in v if k.startswith("ic_held_out_")}
        print(
            f"{m:<38}{t.removeprefix('subject:'):<10}{v['ic_f1_in_sample']:>7.3f}{v['ic_f1_held_out']:>7.3f}"
            f"{v['step_count_error_pct_in_sample']:>8.1f}{v['step_count_error_pct_held_out']:>8.1f}"
            f"{v['cadence_mare_found_bouts_pct_in_sample']:>8.1f}{v['cadence_mare_found_bouts_pct_held_out']:>8.1f}  {chosen}"
        )
    chosen = {
        r["metric"].removeprefix("ic_chosen_"): r["value"] for r in records if r["metric"].startswith("ic_chosen_")
    }
    print(
        "in: the shipped detector (its thresholds were chosen on all these trials); out: the grid setting chosen on the "
        f"other subjects (cadence kept, then minimax of step-count / F1 goal ratios); chosen on all subjects: {chosen}"
    )
