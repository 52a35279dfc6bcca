"""The estimate stage of a session: the start-up calibration from the first seconds, then
the core filters of `estimate.pipeline.TrackEstimator` run sample block by sample block.

With `startup`, the first STARTUP_SPAN_S of samples are held back until the start-up window
is complete, so the filter starts the same way however the input is cut; without it (a live
view) samples are estimated at once."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..estimate.pipeline import STARTUP_SPAN_S, TrackEstimator, choose_method, startup_params
from ..estimate.tracks import Tracks


def _block(t, a, g) -> dict[str, np.ndarray]:
    return {"t": np.asarray(t, np.float64), "a": np.asarray(a, np.float64), "g": np.asarray(g, np.float64)}


def _cat(parts: list[dict]) -> dict[str, np.ndarray]:
    return {
        k: np.concatenate([p[k] for p in parts]) if parts else np.zeros((0,) if k == "t" else (0, 3)) for k in "tag"
    }


class EstimateStage:
    def __init__(
        self,
        placement: str | None,
        variant: str,
        orientation: str,
        startup: bool,
        filter_params: dict | None = None,
        position: bool = True,
    ) -> None:
        self.method = choose_method(placement, variant, orientation, position)
        self.variant = variant
        self.startup = startup
        self.user_params = dict(filter_params or {})
        self.params: dict[str, Any] = dict(self.user_params)
        self.startup_report: dict | None = None
        self.estimator: TrackEstimator | None = None
        self._head: list[dict] = []

    def _start(self, head: dict) -> None:
        if self.startup and len(head["t"]):
            extra, self.startup_report = startup_params(head["t"], head["a"], head["g"], self.variant, self.user_params)
            self.params = {**self.user_params, **extra}
        self.estimator = TrackEstimator(self.method, **self.params)

    def add(self, t, a, g) -> tuple[Tracks, dict] | None:
        """(Tracks, the samples they are of) for what can be estimated now (None while the
        start-up window fills)."""
        blk = _block(t, a, g)
        if self.estimator is None:
            if len(blk["t"]):
                self._head.append(blk)
            head = _cat(self._head)
            if not len(head["t"]) or (self.startup and head["t"][-1] - head["t"][0] < STARTUP_SPAN_S):
                return None
            self._head = []
            self._start(head)
            blk = head
        return self._run(blk)

    def _run(self, blk: dict) -> tuple[Tracks, dict] | None:
        if not len(blk["t"]):
            return None
        return self.estimator.run(blk["t"], blk["a"], blk["g"]), blk

    def finish(self) -> tuple[Tracks, dict] | None:
        if self.estimator is None:
            head = _cat(self._head)
            self._head = []
            if not len(head["t"]):
                return None
            self._start(head)
            return self._run(head)
        return None

    def get_state(self) -> dict[str, Any]:
        head = _cat(self._head)
        return {
            "started": self.estimator is not None,
            "params": self.params,
            "startup_report": self.startup_report,
            "filters": None if self.estimator is None else self.estimator.get_state(),
            "head": {"time_s": head["t"], "acc_m_s2": head["a"], "gyr_rad_s": head["g"]},
        }

    def set_state(self, st: dict[str, Any]) -> None:
        self.params = dict(st["params"])
        self.startup_report = st["startup_report"]
        h = st["head"]
        head = _block(h["time_s"], np.reshape(h["acc_m_s2"], (-1, 3)), np.reshape(h["gyr_rad_s"], (-1, 3)))
        self._head = [head] if len(head["t"]) else []
        self.estimator = None
        if st["started"]:
            self.estimator = TrackEstimator(self.method, **self.params)
            self.estimator.set_state(st["filters"])
