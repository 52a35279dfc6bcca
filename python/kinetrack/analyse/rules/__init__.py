"""Screening rules as plug-ins. A rule reads a time-ordered stream of `Observation`s (events
such as a fall, per-epoch posture and activity, walking bouts, daily summaries) and returns
`Alert`s. The same rule object runs live (feed observations as they are produced) and in batch
(`run_rules` over a whole recording's observations); its state can be saved and restored.

Writing a rule::

    from kinetrack.analyse.rules import Rule, Alert

    class Sleepless(Rule):
        name = "sleepless"
        def __init__(self, max_night_enmo_mg=20.0):
            self.max_night_enmo_mg = max_night_enmo_mg
        def observe(self, obs):
            if obs.kind == "day" and obs.data.get("night_enmo_mg", 0) > self.max_night_enmo_mg:
                return [Alert(self.name, obs.time_s, "info", "restless night", dict(obs.data))]
            return []

Observation kinds: "event" (data["kind"]: "fall", "long_lie", ... with "probability"),
"posture_epoch" (posture code held for epoch_s seconds from time_s: one epoch live, a run of
equal epochs in batch — a rule measures durations from time_s and epoch_s), "enmo_epoch" (enmo_mg, nonwear, epoch_s),
"bout" (walking bout columns), "day" (a daily summary row, time_s = end of the day).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass(frozen=True)
class Observation:
    kind: str
    time_s: float
    data: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Alert:
    rule: str
    time_s: float
    severity: str  # "info", "warning", "urgent"
    message: str
    data: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


class Rule:
    """Base class: override `observe`; state is every public attribute not set in __init__'s
    parameters unless `get_state`/`set_state` are overridden."""

    name = "rule"
    _state_fields: tuple[str, ...] = ()

    def observe(self, obs: Observation) -> list[Alert]:  # pragma: no cover - interface
        raise NotImplementedError

    def get_state(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self._state_fields}

    def set_state(self, state: dict[str, Any]) -> None:
        for k in self._state_fields:
            setattr(self, k, state[k])


def run_rules(rules: Iterable[Rule], observations: Iterable[Observation]) -> list[Alert]:
    """Batch: every observation, in time order, to every rule."""
    rules = list(rules)
    alerts: list[Alert] = []
    for obs in observations:
        for r in rules:
            alerts.extend(r.observe(obs))
    return alerts


def posture_runs(start_s, posture, nonwear, epoch_s: float = 1.0, cut_s=()) -> list[Observation]:
    """Consecutive 1-s posture epochs with the same posture and wear as one `posture_epoch`
    observation whose `epoch_s` is the run's length (a week has 604,800 epochs but a few
    thousand runs). Runs are also cut at the first epoch after each time in `cut_s` (the
    events), so every observation falls on the same side of an event as its epochs would:
    a rule sees the same stream, only coarser, and (measuring durations from `time_s` and
    `epoch_s`) raises the same alerts at the same times."""
    import numpy as np

    start_s = np.asarray(start_s, np.float64)
    if start_s.size == 0:
        return []
    code = np.asarray(posture, np.int64)
    nw = np.asarray(nonwear, bool)
    brk = np.flatnonzero((np.diff(code) != 0) | (np.diff(nw) != 0) | (np.diff(start_s) > epoch_s * 1.5)) + 1
    cuts = np.searchsorted(start_s, np.asarray(list(cut_s), np.float64), side="right")
    first = np.unique(np.concatenate([[0], brk, cuts[(cuts > 0) & (cuts < start_s.size)]])).astype(np.int64)
    last = np.r_[first[1:], start_s.size] - 1
    dur = start_s[last] + epoch_s - start_s[first]
    return [
        Observation("posture_epoch", float(s), {"posture": int(c), "nonwear": bool(w), "epoch_s": float(d)})
        for s, c, w, d in zip(start_s[first], code[first], nw[first], dur)
    ]


def observations(
    result, fall_events: Iterable[dict] = (), days: Iterable[dict] = (), day_s: float = 86400.0
) -> Iterator[Observation]:
    """The observation stream of an analysed recording (`ActivityResult`), time-ordered.
    Posture comes as runs (`posture_runs`); ENMO as 5-s epochs."""
    import heapq

    fall_events = list(fall_events)
    streams: list[list[Observation]] = []
    p = result.posture
    streams.append(
        posture_runs(p["start_s"], p["posture"], p["nonwear"], 1.0, [float(ev["time_s"]) for ev in fall_events])
    )
    e = result.enmo
    streams.append(
        [
            Observation("enmo_epoch", float(s), {"enmo_mg": float(v), "nonwear": bool(nw), "epoch_s": 5.0})
            for s, v, nw in zip(e["start_s"].tolist(), e["enmo_mg"].tolist(), e["nonwear"].tolist())
        ]
    )
    b = result.bouts
    streams.append(
        [
            Observation(
                "bout",
                float(b["end_s"][i]),
                {k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in b.items()},
            )
            for i in range(len(b["start_s"]))
        ]
    )
    streams.append(
        sorted((Observation("event", float(ev["time_s"]), dict(ev)) for ev in fall_events), key=lambda o: o.time_s)
    )
    streams.append([Observation("day", (d["day"] + 1) * day_s, dict(d)) for d in days])
    yield from heapq.merge(*streams, key=lambda o: o.time_s)


def default_rules() -> list[Rule]:
    from .shipped import FallRule, GaitDeclineRule, InactivityRule, LongLieRule, StandingStillRule

    return [FallRule(), LongLieRule(), InactivityRule(), StandingStillRule(), GaitDeclineRule()]
