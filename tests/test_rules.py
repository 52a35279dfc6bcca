"""Screening rules: each shipped rule fires on the situation it is for and not otherwise; the
same objects give the same alerts live (one observation at a time, state saved and restored)
and in batch."""

from __future__ import annotations

import numpy as np

from kinetrack.analyse.rules import Observation, run_rules
from kinetrack.analyse.rules.shipped import (FallRule, GaitDeclineRule, InactivityRule, LongLieRule,
                                             StandingStillRule)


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
    assert [a.rule for a in run_rules([StandingStillRule(max_s=1200.0)], posture_stream([(2, 1300)]))] == ["standing_still"]
    assert run_rules([StandingStillRule(max_s=1200.0)], posture_stream([(2, 600), (3, 10), (2, 600)])) == []


def _enmo(values_mg, start_s):
    return [Observation("enmo_epoch", start_s + 5.0 * i, {"enmo_mg": v, "nonwear": False, "epoch_s": 5.0})
            for i, v in enumerate(values_mg)]


def test_inactivity_in_the_day_only():
    day = _enmo([10.0] * (4 * 720), 9 * 3600.0)  # 4 h still from 09:00
    assert len(run_rules([InactivityRule()], day)) == 1
    night = _enmo([10.0] * (4 * 720), 0.0)  # 00:00–04:00
    assert run_rules([InactivityRule()], night) == []
    active = _enmo(([10.0] * 700 + [100.0] * 20) * 4, 9 * 3600.0)
    assert run_rules([InactivityRule()], active) == []


def _days(values):
    return [Observation("day", (d + 1) * 86400.0, {"day": d, "valid_day": True, "cadence_30_avg": v})
            for d, v in enumerate(values)]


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
