"""Baseline change: a declining simulated patient is detected within weeks, a stable one
rarely alarms; the detector's saved state resumes exactly."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.analyse.baseline import detect_changes
from kinetrack.evaluation.baseline_study import study


def test_decline_detected_and_false_alarms_low():
    r = study(n_patients=10, n_days=112)
    assert r["detected_fraction"] == 1.0
    assert r["delay_days_median"] <= 21  # 0.5 %/day: found before a ~10 % decline
    assert r["false_alarms_per_patient_year"] < 1.0


def test_no_decline_no_detection_of_an_increase_as_decline():
    days = [{"day": d, "valid_day": True, "steps": 5000 + 500 * (d >= 40)} for d in range(80)]
    out = detect_changes(days, {"steps": -1})
    assert not out["steps"]["alarm"].any()
    out = detect_changes(days, {"steps": +1})
    assert out["steps"]["alarm"].any()


def test_state_resume_equals_one_run():
    rng = np.random.default_rng(1)
    x = 1.0 + 0.05 * rng.standard_normal(100)
    x[50:] -= 0.08
    whole = _core.ChangeDetector().run(x)
    a = _core.ChangeDetector()
    first = a.run(x[:37])
    b = _core.ChangeDetector()
    b.set_state(a.get_state())
    second = b.run(x[37:])
    assert np.array_equal(np.r_[first["alarm"], second["alarm"]], whole["alarm"])
    assert np.array_equal(np.r_[first["cusum"], second["cusum"]], whole["cusum"])
    with pytest.raises(_core.CoreError):
        _core.ChangeDetector(direction=2)
    with pytest.raises(_core.CoreError, match="get_state"):
        b.set_state({"nonsense": 1})


@pytest.mark.slow
def test_decline_detected_through_the_pipeline():
    """A declining and a stable simulated patient, every (compressed) day through orientation,
    activity analysis and the daily summary: the measured cadence finds the decline about
    when the true one does, and the stable patient raises no alarm."""
    from kinetrack.evaluation.baseline_study import pipeline_study

    r = pipeline_study(
        n_patients=1,
        n_days=70,
        decline_start_day=42,
        decline_per_day=0.01,
        metrics=("cadence_30_avg",),
        day_fraction=0.02,
        rate_hz=25.0,
    )["cadence_30_avg"]
    assert r["days_measured_fraction"] == 1.0 and abs(r["error_pct_median"]) < 1.0
    (measured,), (true,) = r["measured"]["delays_days"], r["truth"]["delays_days"]
    assert np.isfinite(measured) and measured <= 21 and abs(measured - true) <= 3
    assert r["measured"]["false_alarms"] == 0
