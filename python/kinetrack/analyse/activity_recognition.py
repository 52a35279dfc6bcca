"""Activity recognition for a waist-worn sensor: the six HAPT activities (walking, upstairs,
downstairs, sitting, standing, lying) and the six postural transitions, per sample. Features
and inference run in the Rust core (`kinetrack_core::analyse::har`); the model ships in
`kinetrack/models/activity.json` (see MODEL_CARD.md); its training is
`kinetrack.evaluation.activity_training`.

    labels = recognise_activities(time_s, acc_m_s2, gyr_rad_s).label   # HAPT codes 1..12

Posture enters relative to the recording's own upright direction (learned from its walking),
not as the gravity direction in the sensor frame: tilt angles, and the lean as the difference
of directions, whose sign (forward on the stairs up, back on the way down and when sitting) and
the per-axis spreads still assume a HAPT-like mounting (phone on the waist, x roughly up). Labels come from the most probable window sequence under the postural-transition
physics (sitting becomes standing only through sit-to-stand). Batch only: each window looks
2 s past its end, and the posture context spans ±15 s."""

from __future__ import annotations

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


def decode(time_s, centre_s, probability, classes, **params) -> Activities:
    """Labels per sample from a model's window probabilities (W, C) at window centres (W,): the
    decoding step of `recognise_activities` alone (the same result for the same windows), so
    that one set of probabilities can be decoded under several settings."""
    out = _core.decode_activity(
        np.asarray(time_s, np.float64),
        np.asarray(centre_s, np.float64),
        np.asarray(probability, np.float64),
        [int(c) for c in classes],
        **params,
    )
    return Activities(out["label"], out["centre_s"], out["probability"], list(out["classes"]))
