"""Leave-subjects-out evaluation and model choice of the fall detector (SisFall layout).

The detector's candidates and their features do not depend on the model, so a subject's
result under any model and threshold is computed from its candidates alone (one run of the
detector per subject and fidelity: `falls_training.variant_candidates`): an alarm is a
candidate whose probability reaches the threshold, exactly what the detector would raise.

Nested leave-one-subject-out: for each held-out subject the forest is trained on the other
subjects; its alarm threshold is chosen on an inner leave-one-subject-out over those other
subjects only (a forest without each pair of subjects, predicting both: every pair is fitted
once). The threshold rule is "best on the worst fold" (`choose_threshold`).

A recipe (feature set, forest size, threshold rule) is data: `RECIPES`; the shipped model's is
`DEFAULT_RECIPE`."""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass

import numpy as np

from ..analyse.falls import FEATURE_NAMES

log = logging.getLogger(__name__)

EVAL_VARIANTS = ("full", "thesis")  # 200 Hz and the thesis device; training also uses the remount
TARGET_SENSITIVITY = 0.97  # pooled over the held-out folds
TARGET_WORST_FOLD_SENSITIVITY = 0.90  # every fold (subject with falls): the older faller's target
THRESHOLD_GRID = tuple(round(0.20 + 0.025 * i, 3) for i in range(31))


@dataclass(frozen=True)
class Recipe:
    name: str
    features: tuple[str, ...]
    n_trees: int
    min_samples_leaf: int
    max_depth: int
    threshold_rule: str  # "pooled" (sensitivity target pooled) or "worst-fold" (and per fold)
    about: str

    def columns(self) -> list[int]:
        return [FEATURE_NAMES.index(f) for f in self.features]


_IMPACT_V1 = tuple(FEATURE_NAMES[:15])
# v1 without post_acc_mean_m_s2: |a| at rest is g in every posture, so its value after the
# impact carries only the accelerometer's error (uncalibrated boards read 0.85-0.9 g lying or
# reclined) — a dataset-specific cue, not a physical one.
_IMPACT_V2 = tuple(f for f in _IMPACT_V1 if f != "post_acc_mean_m_s2")

RECIPES: dict[str, Recipe] = {
    r.name: r
    for r in (
        Recipe(
            "impact-v1",
            _IMPACT_V1,
            500,
            5,
            10,
            "pooled",
            "the model shipped until 2026-12-24: 15 impact/orientation/stillness features, "
            "threshold where the pooled inner-CV sensitivity reaches 0.97",
        ),
        Recipe(
            "impact-v1-worst",
            _IMPACT_V1,
            100,
            5,
            10,
            "worst-fold",
            "v1 features, threshold also needing 0.90 on the worst inner fold",
        ),
        Recipe(
            "sequence-v2",
            tuple(FEATURE_NAMES),
            100,
            5,
            10,
            "worst-fold",
            "all 21 features (v1 plus free-fall time, self-referenced fall speed, tilt change, "
            "end tilt, horizontal fraction, rest onset)",
        ),
        Recipe(
            "physical-v2",
            _IMPACT_V2,
            100,
            5,
            10,
            "worst-fold",
            "v1 features without the post-impact |a| level (sensor error, not physics)",
        ),
    )
}
DEFAULT_RECIPE = "physical-v2"


def recipe(name: str) -> Recipe:
    from ..errors import KinetrackError

    if name not in RECIPES:
        raise KinetrackError(f"unknown fall recipe {name!r}; known: {', '.join(RECIPES)}")
    return RECIPES[name]


def fit(rec: Recipe, cands: dict, keep, seed: int = 0):
    """A forest of the recipe on the labelled candidates {(subject, variant): SubjectCandidates}
    whose key passes `keep` (scikit-learn: evaluation/training only)."""
    from sklearn.ensemble import RandomForestClassifier

    cols = rec.columns()
    X = np.vstack([c.features[c.label >= 0][:, cols] for k, c in cands.items() if keep(k)])
    y = np.concatenate([c.label[c.label >= 0] for k, c in cands.items() if keep(k)])
    rf = RandomForestClassifier(
        n_estimators=rec.n_trees,
        max_depth=rec.max_depth,
        min_samples_leaf=rec.min_samples_leaf,
        class_weight="balanced_subsample",
        random_state=seed,
        n_jobs=1,
    )
    return rf.fit(X, y)


def to_model(rec: Recipe, forest, metadata: dict | None = None):
    """The forest as the core's JSON tree model (`models.export_forest`), reading the recipe's
    features by name; metadata records the recipe."""
    import json

    from .. import _core, models

    meta = {"recipe": rec.name, **(metadata or {})}
    return _core.TreeModel(json.dumps(models.export_forest(forest, list(rec.features), meta)))


def _predict(rec: Recipe, rf, c) -> np.ndarray:
    if not len(c.label):
        return np.zeros(0)
    return rf.predict_proba(c.features[:, rec.columns()])[:, 1]


def score(c, p: np.ndarray, threshold: float) -> dict:
    """One subject's result (the fields of `falls_training.evaluate_stream`) from its candidates
    `c` and their fall probabilities `p`: a fall trial is detected if an alarm lies inside it;
    every alarm inside an ADL trial is a false alarm."""
    st = c.stream
    alarm = p >= threshold
    k = c.trial_index
    is_fall = st.is_fall
    hit = np.zeros(len(is_fall), bool)
    hit[k[alarm & (k >= 0)]] = True
    adl = ~is_fall
    fa = alarm & (k >= 0) & adl[np.maximum(k, 0)]
    return {
        "falls": int(is_fall.sum()),
        "falls_detected": int(np.sum(hit & is_fall)),
        "adl_trials": int(adl.sum()),
        "adl_trials_clean": int(np.sum(adl & ~hit)),
        "false_alarms": int(fa.sum()),
        "adl_hours": float(np.sum((st.end_s - st.start_s)[adl])) / 3600.0,
        "missed": [st.trials[i] for i in np.flatnonzero(is_fall & ~hit)],
        "alarmed_adl": [st.trials[i] for i in np.flatnonzero(adl & hit)],
        "false_alarm_list": [
            {
                "trial": st.trials[k[i]],
                "code": st.codes[k[i]],
                "time_in_trial_s": round(float(c.time_s[i] - st.start_s[k[i]]), 3),
                "probability": round(float(p[i]), 4),
            }
            for i in np.flatnonzero(fa)
        ],
        "threshold": threshold,
    }


def choose_threshold(cands: dict, probs: dict, rule: str) -> float:
    """The operating point from held-out probabilities {(subject, variant): p} of the subjects in
    `cands`: the HIGHEST threshold (fewest false alarms in every fold) at which, on each
    evaluated fidelity, the pooled sensitivity reaches TARGET_SENSITIVITY and, with the
    "worst-fold" rule, every subject with falls reaches TARGET_WORST_FOLD_SENSITIVITY. If none
    does, the threshold with the best worst-fold sensitivity (highest among ties)."""
    ok, best = [], []
    for th in THRESHOLD_GRID:
        pooled, worst = [], []
        for v in EVAL_VARIANTS:
            rs = [score(c, probs[k], th) for k, c in cands.items() if k[1] == v and k in probs]
            n = sum(r["falls"] for r in rs)
            if not n:
                continue
            pooled.append(sum(r["falls_detected"] for r in rs) / n)
            worst.append(min(r["falls_detected"] / r["falls"] for r in rs if r["falls"]))
        if not pooled:
            return min(THRESHOLD_GRID)
        good = min(pooled) >= TARGET_SENSITIVITY
        if rule == "worst-fold":
            good = good and min(worst) >= TARGET_WORST_FOLD_SENSITIVITY
        if good:
            ok.append(th)
        best.append((min(worst), th))
    return max(ok) if ok else max(best)[1]


def loso_probabilities(rec: Recipe, cands: dict, seed: int = 0) -> dict:
    """Held-out probabilities {(subject, variant): p}: each subject predicted by a forest trained
    on all other subjects."""
    subs = sorted({k[0] for k in cands})
    out = {}
    for s in subs:
        rf = fit(rec, cands, lambda k: k[0] != s, seed)
        out.update({k: _predict(rec, rf, c) for k, c in cands.items() if k[0] == s})
        log.info("%s seed %d: outer fold %s done", rec.name, seed, s)
    return out


def nested_loso(rec: Recipe, cands: dict, seed: int = 0) -> dict[str, dict]:
    """Per held-out subject: {"threshold", "probabilities": {variant: p}} — the forest trained
    without it, the threshold chosen on the inner folds (forests without it and each other
    subject). Every pair of subjects is fitted once and predicts both."""
    subs = sorted({k[0] for k in cands})
    outer = loso_probabilities(rec, cands, seed)
    inner: dict[str, dict] = {s: {} for s in subs}
    pairs = list(itertools.combinations(subs, 2))
    for n, (a, b) in enumerate(pairs):
        rf = fit(rec, cands, lambda k: k[0] not in (a, b), seed)
        for k, c in cands.items():
            if k[0] == b:
                inner[a][k] = _predict(rec, rf, c)  # outer fold a, inner fold b
            elif k[0] == a:
                inner[b][k] = _predict(rec, rf, c)
        if (n + 1) % 10 == 0 or n + 1 == len(pairs):
            log.info("%s seed %d: inner pairs %d/%d", rec.name, seed, n + 1, len(pairs))
    result = {}
    for s in subs:
        others = {k: c for k, c in cands.items() if k[0] != s}
        th = choose_threshold(others, inner[s], rec.threshold_rule)
        result[s] = {
            "threshold": th,
            "probabilities": {k[1]: p for k, p in outer.items() if k[0] == s},
        }
    return result
