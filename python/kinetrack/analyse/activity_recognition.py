"""Activity recognition for a waist-worn sensor: the six HAPT activities (walking, upstairs,
downstairs, sitting, standing, lying) and the six postural transitions, per sample. Features
and inference run in the Rust core (`kinetrack_core::analyse::har`); the model ships in
`kinetrack/models/activity.json` (see MODEL_CARD.md).

    labels = recognise_activities(time_s, acc_m_s2, gyr_rad_s).label   # HAPT codes 1..12

Posture enters relative to the recording's own upright direction (learned from its walking),
not as the gravity direction in the sensor frame: tilt angles, and the lean as the difference
of directions, whose sign (forward on the stairs up, back on the way down and when sitting) and
the per-axis spreads still assume a HAPT-like mounting (phone on the waist, x roughly up). Labels come from the most probable window sequence under the postural-transition
physics (sitting becomes standing only through sit-to-stand). Batch only: each window looks
2 s past its end, and the posture context spans ±15 s."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from .. import _core, models

FEATURE_NAMES: list[str] = list(_core.activity_feature_names())
ACTIVITY_NAMES: list[str] = list(_core.activity_names())
ACTIVITIES = (1, 2, 3, 4, 5, 6)
TRANSITIONS = (7, 8, 9, 10, 11, 12)
MODEL_NAME = "activity"


def load_model(path=None) -> _core.TreeModel:
    return models.load(path or MODEL_NAME)


@dataclass
class Activities:
    label: np.ndarray  # (N,) HAPT code per sample
    centre_s: np.ndarray  # (W,) window centres
    probability: np.ndarray  # (W, C) smoothed window probabilities
    classes: list[int]

    def names(self) -> list[str]:
        return [ACTIVITY_NAMES[int(c) - 1] for c in self.label]


def windows(time_s, acc_m_s2, gyr_rad_s, **params) -> tuple[np.ndarray, np.ndarray]:
    return _core.activity_windows(
        np.asarray(time_s, np.float64), np.asarray(acc_m_s2, np.float64), np.asarray(gyr_rad_s, np.float64), **params
    )


def recognise_activities(time_s, acc_m_s2, gyr_rad_s, model=None, **params) -> Activities:
    if model is None or isinstance(model, str):
        model = load_model(model)
    out = _core.classify_activity(
        np.asarray(time_s, np.float64),
        np.asarray(acc_m_s2, np.float64),
        np.asarray(gyr_rad_s, np.float64),
        model,
        **params,
    )
    return Activities(out["label"], out["centre_s"], out["probability"], list(out["classes"]))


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
    from ..bench import thesis_device

    t, g, a, _ = thesis_device.reduce(session.time_s, session.gyr_rad_s, session.acc_m_s2, seed=seed)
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
