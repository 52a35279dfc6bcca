"""The shipped screening rules: a fall, a long lie, unusually long inactivity in the day,
standing still in one place for a long time, and a decline of gait against the own baseline.

Durations are measured from an observation's `time_s` and `epoch_s`, and an alert is dated at
the moment its condition has lasted long enough (not at the observation that revealed it), so
1-s epochs live and runs of epochs in batch give the same alerts at the same times."""

from __future__ import annotations

from ... import _core
from . import Alert, Observation, Rule

DAY_S = 86400.0


class FallRule(Rule):
    """A fall event from the fall detector (part of the stream, see `analyse.falls`)."""

    name = "fall"

    def __init__(self, min_probability: float = 0.0) -> None:
        self.min_probability = min_probability

    def observe(self, obs: Observation) -> list[Alert]:
        if (
            obs.kind == "event"
            and obs.data.get("kind") == "fall"
            and float(obs.data.get("probability", 1.0)) >= self.min_probability
        ):
            return [Alert(self.name, obs.time_s, "urgent", "possible fall", dict(obs.data))]
        return []


class LongLieRule(Rule):
    """Lying for `max_lie_s` without getting up after a fall (or the detector's own long-lie
    event)."""

    name = "long_lie"
    _state_fields = ("fall_time_s", "lying_since_s", "alerted")

    def __init__(self, max_lie_s: float = 600.0, after_fall_within_s: float = 120.0) -> None:
        self.max_lie_s = max_lie_s
        self.after_fall_within_s = after_fall_within_s
        self.fall_time_s: float | None = None
        self.lying_since_s: float | None = None
        self.alerted = False

    def observe(self, obs: Observation) -> list[Alert]:
        if obs.kind == "event" and obs.data.get("kind") == "long_lie":
            self.alerted = True
            return [Alert(self.name, obs.time_s, "urgent", "long lie after a fall", dict(obs.data))]
        if obs.kind == "event" and obs.data.get("kind") == "fall":
            self.fall_time_s, self.lying_since_s, self.alerted = obs.time_s, None, False
            return []
        if obs.kind != "posture_epoch" or self.fall_time_s is None:
            return []
        if obs.data["posture"] == 0 and not obs.data["nonwear"]:
            if self.lying_since_s is None:
                if obs.time_s - self.fall_time_s > self.after_fall_within_s:
                    self.fall_time_s = None  # got up or lay down much later: not after the fall
                    return []
                self.lying_since_s = obs.time_s
            if not self.alerted and obs.time_s + obs.data["epoch_s"] - self.lying_since_s >= self.max_lie_s:
                self.alerted = True
                return [
                    Alert(
                        self.name,
                        self.lying_since_s + self.max_lie_s,
                        "urgent",
                        f"lying for {self.max_lie_s / 60:.0f} min after a fall",
                        {"fall_time_s": self.fall_time_s},
                    )
                ]
        elif obs.data["posture"] in (2, 3):
            self.fall_time_s = self.lying_since_s = None
        return []


class InactivityRule(Rule):
    """No activity above the sedentary cut-point for `max_inactive_s` during the day
    (`day_start_h`–`day_end_h`), while worn."""

    name = "inactivity"
    _state_fields = ("since_s", "alerted")

    def __init__(
        self,
        max_inactive_s: float = 3 * 3600.0,
        threshold_mg: float = 47.4,
        day_start_h: float = 8.0,
        day_end_h: float = 21.0,
    ) -> None:
        self.max_inactive_s, self.threshold_mg = max_inactive_s, threshold_mg
        self.day_start_h, self.day_end_h = day_start_h, day_end_h
        self.since_s: float | None = None
        self.alerted = False

    def observe(self, obs: Observation) -> list[Alert]:
        if obs.kind != "enmo_epoch":
            return []
        hour = (obs.time_s % DAY_S) / 3600.0
        if (
            obs.data["nonwear"]
            or not (self.day_start_h <= hour < self.day_end_h)
            or obs.data["enmo_mg"] >= self.threshold_mg
        ):
            self.since_s, self.alerted = None, False
            return []
        if self.since_s is None:
            self.since_s = obs.time_s
        if not self.alerted and obs.time_s + obs.data["epoch_s"] - self.since_s >= self.max_inactive_s:
            self.alerted = True
            return [
                Alert(
                    self.name,
                    self.since_s + self.max_inactive_s,
                    "warning",
                    f"inactive for {self.max_inactive_s / 3600:.1f} h in the day",
                    {"since_s": self.since_s},
                )
            ]
        return []


class StandingStillRule(Rule):
    """Standing without moving for `max_s` (at the sink, lost, unable to sit)."""

    name = "standing_still"
    _state_fields = ("since_s", "alerted")

    def __init__(self, max_s: float = 20 * 60.0) -> None:
        self.max_s = max_s
        self.since_s: float | None = None
        self.alerted = False

    def observe(self, obs: Observation) -> list[Alert]:
        if obs.kind != "posture_epoch":
            return []
        if obs.data["posture"] != 2 or obs.data["nonwear"]:
            self.since_s, self.alerted = None, False
            return []
        if self.since_s is None:
            self.since_s = obs.time_s
        if not self.alerted and obs.time_s + obs.data["epoch_s"] - self.since_s >= self.max_s:
            self.alerted = True
            return [
                Alert(
                    self.name,
                    self.since_s + self.max_s,
                    "warning",
                    f"standing still for {self.max_s / 60:.0f} min",
                    {"since_s": self.since_s},
                )
            ]
        return []


class GaitDeclineRule(Rule):
    """A sustained decline of a daily gait metric against the patient's own baseline (CUSUM in
    the core, `ChangeDetector`). The metric defaults to `cadence_30_avg`; with walking speed
    from the position stage use `ws_30_avg`."""

    name = "gait_decline"

    def __init__(self, metric: str = "cadence_30_avg", valid_days_only: bool = True, **change_params) -> None:
        self.metric = metric
        self.valid_days_only = valid_days_only
        self.detector = _core.ChangeDetector(direction=-1, **change_params)

    def observe(self, obs: Observation) -> list[Alert]:
        if obs.kind != "day":
            return []
        v = obs.data.get(self.metric, float("nan"))
        if self.valid_days_only and not obs.data.get("valid_day", True):
            v = float("nan")
        r = self.detector.run([v])
        if bool(r["alarm"][0]):
            return [
                Alert(
                    self.name,
                    obs.time_s,
                    "warning",
                    f"{self.metric} declined against the baseline",
                    {"day": obs.data.get("day"), "value": v, "z": float(r["z"][0])},
                )
            ]
        return []

    def get_state(self) -> dict:
        return {"detector": self.detector.get_state()}

    def set_state(self, state: dict) -> None:
        self.detector.set_state(state["detector"])
