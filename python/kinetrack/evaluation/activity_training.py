"""Training and scoring of the activity recogniser (HAPT sessions): window targets, the forest
recipe of the shipped model (scikit-learn, evaluation only), the thesis-device reduction of a
session and the per-sample score."""

from __future__ import annotations

import json

import numpy as np

from .. import _core, models
from ..analyse.activity_recognition import ACTIVITIES, FEATURE_NAMES, TRANSITIONS, windows


def window_labels(time_s: np.ndarray, label: np.ndarray, centre_s: np.ndarray) -> np.ndarray:
    """The label of the sample nearest each window centre (the training target)."""
    if len(centre_s) == 0:
        return np.zeros(0, np.int64)
    i = np.clip(np.searchsorted(time_s, centre_s), 1, len(time_s) - 1)
    i = np.where(np.abs(time_s[i - 1] - centre_s) <= np.abs(time_s[i] - centre_s), i - 1, i)
    return label[i]


# The recipe of the shipped model. Bounded depth and leaf size keep the file small (ExtraTrees
# grown out scored about the same under subject CV at ten times the size).
FOREST = dict(n_estimators=30, max_depth=14, min_samples_leaf=4)


def fit_forest(X: np.ndarray, y: np.ndarray, seed: int = 0):
    """The training recipe (one place, used by the script and by `bench activity --cv`)."""
    from sklearn.ensemble import RandomForestClassifier

    rf = RandomForestClassifier(**FOREST, random_state=seed, n_jobs=1)
    return rf.fit(X, y)


def to_model(forest, metadata: dict | None = None) -> _core.TreeModel:
    return _core.TreeModel(json.dumps(models.export_forest(forest, FEATURE_NAMES, metadata)))


def training_windows(sessions, as_thesis_device: bool = False, seed: int = 0):
    """[(user, X, y)] per session; windows whose centre sample is unlabelled are dropped."""
    out = []
    for s in sessions:
        t, a, g = prepare(s, as_thesis_device, seed)
        c, X = windows(t, a, g)
        y = window_labels(s.time_s, s.label, c)
        keep = y > 0
        out.append((s.user, X[keep], y[keep]))
    return out


def prepare(session, as_thesis_device: bool = False, seed: int = 0):
    if not as_thesis_device:
        return session.time_s, session.acc_m_s2, session.gyr_rad_s
    from ..sim import thesis_device

    t, a, g, _ = thesis_device.reduce(session.time_s, session.acc_m_s2, session.gyr_rad_s, seed=seed)
    return t, a, g


def score(true: np.ndarray, pred: np.ndarray) -> dict:
    """Per-sample accuracy on the six activities and macro-F1 over the six transitions
    (both on labelled samples only)."""
    act = np.isin(true, ACTIVITIES)
    f1 = []
    for c in TRANSITIONS:
        tp = np.sum((pred == c) & (true == c))
        fp = np.sum((pred == c) & (true != c) & (true > 0))
        fn = np.sum((pred != c) & (true == c))
        if tp + fp + fn:
            f1.append(2 * tp / (2 * tp + fp + fn))
    return {
        "accuracy": float(np.mean(pred[act] == true[act])) if act.any() else float("nan"),
        "transition_macro_f1": float(np.mean(f1)) if f1 else float("nan"),
        "n_activity_samples": int(act.sum()),
        "n_transition_samples": int(np.isin(true, TRANSITIONS).sum()),
    }
