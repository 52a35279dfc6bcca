"""Screening rules: each shipped rule fires on the situation it is for and not otherwise; the
same objects give the same alerts live (one observation at a time, state saved and restored)
and in batch."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack.analyse.rules import Observation, run_rules
from kinetrack.analyse.rules.shipped import FallRule, GaitDeclineRule, InactivityRule, LongLieRule, StandingStillRule


def posture_stream(plan):
    t = 0.0
    for code, dur in plan:
        for _ in range(int(dur)):
            yield Observation("posture_epoch", t, {"posture": code, "nonwear": False, "epoch_s": 1.0})
            t += 1.0


def test_fall_then_long_lie_and_getting_up_in_time():
    fall = Observation("event", 100.0, {"kind": "fall", "probability": 0.9, "time_s": 100.0})
    lie = [o for o in posture_stream([(3, 100), (0, 900)])]
    alerts = run_rules([FallRule(), LongLieRule(max_lie_s=600.0)], sorted([fall, *lie], key=lambda o: o.time_s))
    assert [a.rule for a in alerts] == ["fall", "long_lie"]
    assert 690.0 <= alerts[1].time_s <= 710.0
    got_up = [o for o in posture_stream([(3, 100), (0, 300), (2, 600)])]
    alerts = run_rules([LongLieRule(max_lie_s=600.0)], sorted([fall, *got_up], key=lambda o: o.time_s))
    assert alerts == []
    # Lying at night without a fall is no long lie.
    assert run_rules([LongLieRule()], posture_stream([(0, 4000)])) == []


def test_standing_still_and_walking_about():
    assert [a.rule for a in run_rules([StandingStillRule(max_s=1200.0)], posture_stream([(2, 1300)]))] == [
        "standing_still"
    ]
    assert run_rules([StandingStillRule(max_s=1200.0)], posture_stream([(2, 600), (3, 10), (2, 600)])) == []


def _enmo(values_mg, start_s):
    return [
        Observation("enmo_epoch", start_s + 5.0 * i, {"enmo_mg": v, "nonwear": False, "epoch_s": 5.0})
        for i, v in enumerate(values_mg)
    ]


def test_inactivity_in_the_day_only():
    day = _enmo([10.0] * (4 * 720), 9 * 3600.0)  # 4 h still from 09:00
    assert len(run_rules([InactivityRule()], day)) == 1
    night = _enmo([10.0] * (4 * 720), 0.0)  # 00:00–04:00
    assert run_rules([InactivityRule()], night) == []
    active = _enmo(([10.0] * 700 + [100.0] * 20) * 4, 9 * 3600.0)
    assert run_rules([InactivityRule()], active) == []


def _days(values):
    return [
        Observation("day", (d + 1) * 86400.0, {"day": d, "valid_day": True, "cadence_30_avg": v})
        for d, v in enumerate(values)
    ]


def test_gait_decline_live_equals_batch_and_no_alarm_when_stable():
    rng = np.random.default_rng(4)
    stable = 105 + 2 * rng.standard_normal(120)
    assert run_rules([GaitDeclineRule()], _days(stable)) == []
    declining = stable.copy()
    declining[60:] -= np.arange(60) * 0.3
    batch = run_rules([GaitDeclineRule()], _days(declining))
    assert batch and batch[0].data["day"] > 60
    rule = GaitDeclineRule()
    live = []
    for obs in _days(declining):
        live += rule.observe(obs)
        saved = rule.get_state()
        rule = GaitDeclineRule()
        rule.set_state(saved)
    assert [(a.time_s, a.data["day"]) for a in live] == [(a.time_s, a.data["day"]) for a in batch]


def test_posture_runs_give_the_same_alerts_as_one_epoch_at_a_time():
    from kinetrack.analyse.rules import posture_runs

    rng = np.random.default_rng(7)
    # A day of random posture holds (lying, sitting, standing, moving) with a long stand, a
    # fall in the middle of a lying run's neighbourhood and non-wear.
    codes = np.concatenate([np.full(int(rng.integers(5, 1500)), rng.integers(0, 4)) for _ in range(60)])
    codes = np.concatenate([codes, np.full(1500, 2), np.full(30, 3), np.full(900, 0), codes[:2000]])
    nonwear = np.zeros(len(codes), bool)
    nonwear[3000:3400] = True
    start = np.arange(len(codes), dtype=float)
    lying_start = float(len(codes) - 2000 - 900)
    t_fall = lying_start + 0.6  # the detector's time falls inside the first lying epoch
    fall = Observation("event", t_fall, {"kind": "fall", "probability": 0.9, "time_s": t_fall})
    epochs = [
        Observation("posture_epoch", float(s), {"posture": int(c), "nonwear": bool(w), "epoch_s": 1.0})
        for s, c, w in zip(start, codes, nonwear)
    ]
    runs = posture_runs(start, codes, nonwear, 1.0, [t_fall])
    assert len(runs) < len(epochs) / 50
    assert sum(o.data["epoch_s"] for o in runs) == len(epochs)

    def alerts(stream):
        rules = [LongLieRule(max_lie_s=600.0), StandingStillRule(max_s=1200.0)]
        merged = sorted([fall, *stream], key=lambda o: (o.time_s, o.kind != "posture_epoch"))
        return [(a.rule, a.time_s) for a in run_rules(rules, merged)]

    per_epoch = alerts(epochs)
    assert ("long_lie", pytest.approx(lying_start + 1.0 + 600.0)) in per_epoch
    assert any(r == "standing_still" for r, _ in per_epoch)
    assert alerts(runs) == per_epoch
