"""Fall detection and the long-lie alert on a continuous stream (the detector lives in the
Rust core: `kinetrack_core::analyse::falls`; this wraps it and loads the shipped model; the
training and evaluation on SisFall-layout data is `kinetrack.evaluation.falls_training`).

    result = detect_falls(time_s, acc_m_s2, gyr_rad_s)
    result.events   # [{"kind": "fall"|"long_lie", "time_s", "decided_s", "confidence"}]

Streaming: `FallStream()` keeps the detector between chunks (`update(t, acc, gyr)` → events);
`get_state()`/`set_state()` resume exactly."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _core, models

FEATURE_NAMES: list[str] = list(_core.FallDetector.feature_names())
MODEL_NAME = "falls"


def load_model(path=None) -> _core.TreeModel:
    return models.load(path or MODEL_NAME)


@dataclass
class FallResult:
    events: list[dict]
    candidate_time_s: np.ndarray
    candidate_features: np.ndarray
    candidate_probability: np.ndarray

    @property
    def falls(self) -> list[dict]:
        return [e for e in self.events if e["kind"] == "fall"]

    @property
    def long_lies(self) -> list[dict]:
        return [e for e in self.events if e["kind"] == "long_lie"]


def detector(model: _core.TreeModel | None | str = "shipped", **params) -> _core.FallDetector:
    """A core FallDetector; model "shipped" (default), a TreeModel, or None (candidates only)."""
    if isinstance(model, str):
        model = load_model(None if model == "shipped" else model)
    if model is not None and "alarm_probability" not in params:
        # The model's operating point, chosen when it was trained (see MODEL_CARD.md).
        th = (model.metadata or {}).get("alarm_probability")
        if th is not None:
            params["alarm_probability"] = float(th)
    return _core.FallDetector(model, **params)


def detect_falls(time_s, acc_m_s2, gyr_rad_s, model="shipped", **params) -> FallResult:
    """Batch run over a whole recording (the same detector the live stream uses)."""
    d = detector(model, **params)
    out = d.run(np.asarray(time_s, np.float64), np.asarray(acc_m_s2, np.float64), np.asarray(gyr_rad_s, np.float64))
    return FallResult(out["events"], out["candidate_time_s"], out["candidate_features"], out["candidate_probability"])


class FallStream:
    """Live use: feed chunks as they arrive; events come out `post_s` after the impact."""

    def __init__(self, model="shipped", **params):
        self._d = detector(model, **params)

    def update(self, time_s, acc_m_s2, gyr_rad_s) -> list[dict]:
        return self._d.run(
            np.asarray(time_s, np.float64), np.asarray(acc_m_s2, np.float64), np.asarray(gyr_rad_s, np.float64)
        )["events"]

    def get_state(self) -> dict:
        return self._d.get_state()

    def set_state(self, state: dict) -> None:
        self._d.set_state(state)
