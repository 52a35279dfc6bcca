"""Training, model selection and scoring of the activity recogniser (HAPT sessions): window
targets, the forest recipe of the shipped model (scikit-learn, evaluation only), the candidate
settings and the rule that chose among them (leave-subjects-out, worst fold), cached window
features, and the per-sample score."""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _core, models
from ..analyse.activity_recognition import ACTIVITIES, FEATURE_NAMES, TRANSITIONS, windows

log = logging.getLogger(__name__)


def window_labels(time_s: np.ndarray, label: np.ndarray, centre_s: np.ndarray) -> np.ndarray:
    """The label of the sample nearest each window centre (the training target)."""
    if len(centre_s) == 0:
        return np.zeros(0, np.int64)
    i = np.clip(np.searchsorted(time_s, centre_s), 1, len(time_s) - 1)
    i = np.where(np.abs(time_s[i - 1] - centre_s) <= np.abs(time_s[i] - centre_s), i - 1, i)
    return label[i]


# Forest settings compared under leave-subjects-out (`kinetrack bench activity --select`):
# capacity (trees, depth, leaf size) and class balance. The shipped one is `FOREST`.
FOREST_CANDIDATES: dict[str, dict] = {
    "rf30-d14-l4": dict(n_estimators=30, max_depth=14, min_samples_leaf=4),
    "rf30-d14-l4-balanced": dict(n_estimators=30, max_depth=14, min_samples_leaf=4, class_weight="balanced_subsample"),
    "rf30-d10-l8": dict(n_estimators=30, max_depth=10, min_samples_leaf=8),
    "rf50-d14-l4": dict(n_estimators=50, max_depth=14, min_samples_leaf=4),
    "rf50-d18-l2": dict(n_estimators=50, max_depth=18, min_samples_leaf=2),
    "rf80-d18-l2": dict(n_estimators=80, max_depth=18, min_samples_leaf=2),
}
FOREST_NAME = "rf80-d18-l2"
FOREST = FOREST_CANDIDATES[FOREST_NAME]

# Sequence-decoder settings compared on the same held-out window probabilities (core `har::Params`
# keywords; the shipped ones are the core's defaults). "flat-6.4s" is the decoder before bout
# durations: one state per class, stay probability 0.95 per 0.32-s window (mean 6.4 s for all).
DECODER_CANDIDATES: dict[str, dict] = {
    "flat-6.4s": dict(activity_mean_s=6.4, transition_min_s=0.32, transition_mean_s=6.4),
    "flat-6.4s-nosmooth": dict(activity_mean_s=6.4, transition_min_s=0.32, transition_mean_s=6.4, smooth_windows=0),
}
for _act in (10.0, 20.0, 60.0):
    for _tmin, _tmean in ((0.32, 3.5), (1.28, 3.5), (1.6, 3.5), (1.92, 3.5), (2.24, 3.5), (1.28, 5.0), (1.92, 5.0)):
        DECODER_CANDIDATES[f"act{_act:g}s-tr{_tmin:g}-{_tmean:g}s"] = dict(
            activity_mean_s=_act, transition_min_s=_tmin, transition_mean_s=_tmean
        )


def fit_forest(X: np.ndarray, y: np.ndarray, seed: int = 0, setting: dict | None = None):
    """The training recipe (one place, used by the script and by `bench activity`)."""
    from sklearn.ensemble import RandomForestClassifier

    rf = RandomForestClassifier(**(setting or FOREST), random_state=seed, n_jobs=1)
    return rf.fit(X, y)


def to_model(forest, metadata: dict | None = None) -> _core.TreeModel:
    return _core.TreeModel(json.dumps(models.export_forest(forest, FEATURE_NAMES, metadata)))


def folds(users, n_folds: int) -> list[list[int]]:
    """Grouped k-fold by subject: fold k holds users[k::n_folds] of the sorted users (every
    user is held out exactly once; LOSO when n_folds equals the number of users)."""
    users = sorted(users)
    if not 2 <= n_folds <= len(users):
        raise ValueError(f"folds must be 2..{len(users)} (the number of users); got {n_folds}")
    return [users[k::n_folds] for k in range(n_folds)]


def fold_score(accuracy: float, transition_f1: float) -> float:
    """The selection score of one held-out fold: the mean of 6-class accuracy and transition
    macro-F1 (the two goals count equally)."""
    return 0.5 * (accuracy + transition_f1)


TIE_S = 0.001


def choose(per_fold: dict[str, list[float]]) -> str:
    """The setting whose WORST fold scores best (a default must hold on the people it was not
    tuned on, and the worst fold is the nearest to a new patient the data offer); settings within
    `TIE_S` of that are split by their mean over folds."""
    worst = {k: min(v) for k, v in per_fold.items()}
    best = max(worst.values())
    tied = [k for k in per_fold if worst[k] >= best - TIE_S]
    return max(tied, key=lambda k: float(np.mean(per_fold[k])))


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


@dataclass
class SessionWindows:
    """One session's windows as a model sees them, with the per-sample truth to score against."""

    user: int
    session: int
    time_s: np.ndarray  # (N,) sample times the labels are given at
    true: np.ndarray  # (N,) HAPT label per sample
    centre_s: np.ndarray  # (W,)
    X: np.ndarray  # (W, K) features
    y: np.ndarray  # (W,) label of the sample nearest each centre (training target; -1 unlabelled)
    clipped: np.ndarray  # (6,) samples at the thesis device's rails (acc xyz, gyr xyz); 0 at full rate


def session_windows(sessions, kind: str, cache_dir: Path | None = None) -> list[SessionWindows]:
    """Windows of every session: kind "full" (the data as recorded), "thesis-train" (reduced to
    the thesis device with seed 0, the training recipe) or "thesis-eval" (reduced with seed =
    session number, the benchmark's). Cached in `cache_dir` as .npz keyed by the data, the core
    build and the feature names, so that several selection runs compute them once."""
    key = None
    if cache_dir is not None:
        so = Path(_core.__file__).stat()
        h = hashlib.sha1(
            json.dumps(
                [
                    kind,
                    FEATURE_NAMES,
                    so.st_size,
                    so.st_mtime_ns,
                    [(s.user, s.session, len(s.time_s)) for s in sessions],
                ]
            ).encode()
        ).hexdigest()[:16]
        key = Path(cache_dir) / f"hapt-windows-{kind}-{h}.npz"
        if key.is_file():
            z = np.load(key)
            return [
                SessionWindows(
                    int(z[f"{i}_user"]),
                    int(z[f"{i}_session"]),
                    *(z[f"{i}_{f}"] for f in ("time_s", "true", "centre_s", "X", "y", "clipped")),
                )
                for i in range(int(z["n"]))
            ]
    from ..sim import thesis_device

    out = []
    for s in sessions:
        if kind == "full":
            t, a, g, true, clip = s.time_s, s.acc_m_s2, s.gyr_rad_s, s.label, np.zeros(6)
        elif kind in ("thesis-train", "thesis-eval"):
            seed = 0 if kind == "thesis-train" else s.session
            t, a, g, idx = thesis_device.reduce(s.time_s, s.acc_m_s2, s.gyr_rad_s, seed=seed)
            true = s.label[idx]
            n = thesis_device.clipped_counts(a, g)
            clip = np.concatenate([n["acc"], n["gyr"]]).astype(np.float64)
        else:
            raise ValueError(f"unknown window kind {kind!r}")
        c, X = windows(t, a, g)
        out.append(SessionWindows(s.user, s.session, t, true, c, X, window_labels(s.time_s, s.label, c), clip))
        log.info("windows %s user %d session %d: %d", kind, s.user, s.session, len(c))
    if key is not None:
        key.parent.mkdir(parents=True, exist_ok=True)
        arrays = {"n": np.array(len(out))}
        for i, w in enumerate(out):
            for f, v in vars(w).items():
                arrays[f"{i}_{f}"] = np.asarray(v)
        np.savez(key, **arrays)
    return out


def stack(rows: list[SessionWindows]) -> tuple[np.ndarray, np.ndarray]:
    """Training matrix of the labelled windows."""
    X = np.vstack([r.X[r.y > 0] for r in rows])
    y = np.concatenate([r.y[r.y > 0] for r in rows])
    return X, y


def counts(true: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """What the score is made of, summable over samples, users and folds: [correct activity
    samples, activity samples, then per transition 7..12 its tp, fp, fn] (labelled samples only:
    an unlabelled sample is neither a true nor a false positive)."""
    act = np.isin(true, ACTIVITIES)
    out = [np.sum(pred[act] == true[act]), act.sum()]
    for c in TRANSITIONS:
        out += [
            np.sum((pred == c) & (true == c)),
            np.sum((pred == c) & (true != c) & (true > 0)),
            np.sum((pred != c) & (true == c)),
        ]
    return np.array(out, np.int64)


def score_counts(n: np.ndarray) -> dict:
    """Per-sample accuracy on the six activities and macro-F1 over the six transitions (each
    transition's F1 from its summed tp/fp/fn; transitions absent from truth and prediction are
    left out of the mean)."""
    f1 = []
    for j in range(len(TRANSITIONS)):
        tp, fp, fn = n[2 + 3 * j : 5 + 3 * j]
        if tp + fp + fn:
            f1.append(2 * tp / (2 * tp + fp + fn))
    return {
        "accuracy": float(n[0] / n[1]) if n[1] else float("nan"),
        "transition_macro_f1": float(np.mean(f1)) if f1 else float("nan"),
        "n_activity_samples": int(n[1]),
        "n_transition_samples": int(sum(n[2 + 3 * j] + n[4 + 3 * j] for j in range(len(TRANSITIONS)))),
    }


def score(true: np.ndarray, pred: np.ndarray) -> dict:
    """`score_counts` of one label sequence."""
    return score_counts(counts(true, pred))
