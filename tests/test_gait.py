"""Initial contacts and walking bouts against simulator ground truth and the mobgap lab trials."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.analyse import gait, gait_eval
from kinetrack.analyse.activity import analyse_arrays
from kinetrack.bench import thesis_device
from kinetrack.sim.patient import Segment, DayPlan, render_day


def _walk_day(cadence=100.0, walk_s=120.0, seed=0):
    plan = DayPlan(0, [Segment(0.0, 30.0, "standing"),
                       Segment(30.0, walk_s, "walking", cadence_spm=cadence, speed_m_s=1.0),
                       Segment(30.0 + walk_s, 60.0, "sitting")], cadence, 1.0)
    return render_day(plan, rate_hz=100.0, seed=seed)


@pytest.mark.parametrize("cadence", [70.0, 100.0, 125.0])
def test_contacts_match_simulated_heel_strikes(cadence):
    d = _walk_day(cadence)
    idx = _core.detect_initial_contacts(d.time_s, d.acc_m_s2, d.gyr_rad_s, d.quat)
    found = d.time_s[idx]
    assert gait_eval.ic_f1(found, d.ic_time_s, 0.1) > 0.97
    b = _core.walking_bouts(found)
    assert len(b["start_s"]) == 1
    assert abs(b["cadence_spm"][0] - cadence) / cadence < 0.01


def test_estimated_orientation_gives_the_same_steps():
    d = _walk_day()
    found = d.time_s[gait.initial_contacts(d.time_s, d.acc_m_s2, d.gyr_rad_s)]
    assert gait_eval.ic_f1(found, d.ic_time_s, 0.1) > 0.97


def test_thesis_device_timing_and_clipping():
    d = _walk_day()
    t, g, a, idx = thesis_device.reduce(d.time_s, d.gyr_rad_s, d.acc_m_s2, seed=1)
    found = t[gait.initial_contacts(t, a, g, d.quat[idx])]
    assert gait_eval.ic_f1(found, d.ic_time_s, 0.1) > 0.95


def test_no_steps_while_sitting_and_standing():
    plan = DayPlan(0, [Segment(0.0, 300.0, "sitting"), Segment(300.0, 300.0, "standing")])
    d = render_day(plan, seed=2)
    assert len(_core.detect_initial_contacts(d.time_s, d.acc_m_s2, d.gyr_rad_s, d.quat)) == 0


def test_chunked_analysis_finds_the_same_contacts():
    d = _walk_day(walk_s=300.0)
    whole = analyse_arrays(d.time_s, d.acc_m_s2, d.gyr_rad_s, d.quat, chunk_rows=10**9).ic_time_s
    chunked = analyse_arrays(d.time_s, d.acc_m_s2, d.gyr_rad_s, d.quat, chunk_rows=7000).ic_time_s
    assert gait_eval.match_count(chunked, whole, 0.02) >= len(whole) - 1
    assert abs(len(chunked) - len(whole)) <= 1


def test_bad_input_is_named():
    t = np.arange(100) * 0.01
    a = np.tile([0.0, 0.0, 9.81], (100, 1))
    g = np.zeros((100, 3))
    q = np.tile([1.0, 0, 0, 0], (100, 1))
    with pytest.raises(_core.CoreError, match="deg/s"):
        _core.detect_initial_contacts(t, a, g + 100.0, q)
    with pytest.raises(_core.CoreError, match="looks like g"):
        _core.detect_initial_contacts(t, a / 9.81, g, q)
    with pytest.raises(_core.CoreError, match="time"):
        _core.detect_initial_contacts(t[::-1], a, g, q)
    with pytest.raises(_core.CoreError, match="unknown initial-contact parameter"):
        _core.detect_initial_contacts(t, a, g, q, cutof_hz=3.0)
    with pytest.raises(_core.CoreError, match="increase"):
        _core.walking_bouts([1.0, 0.5])


def test_scoring_rules():
    assert gait_eval.ic_f1([1.0, 2.0], [1.1, 2.2]) == pytest.approx(1.0)
    assert gait_eval.ic_f1([1.0, 2.0], [1.1, 2.3]) == pytest.approx(0.5)
    assert gait_eval.ic_f1([1.0], [1.0, 1.2]) == pytest.approx(2 / 3)
    assert gait_eval.cadence_errors_pct([0, 0.5, 1.0, 1.5], [0.0], [1.5], [120.0])[0] == pytest.approx(0.0)
    assert gait_eval.cadence_errors_pct([0.0], [0.0], [1.5], [120.0])[0] == 100.0


@pytest.mark.slow
def test_mobgap_lab_trials_against_the_reference(data_root):
    from kinetrack.bench import gait as bench

    trials = [bench.load_trial(p) for p in sorted((data_root / "reference-trials").glob("mobgap-lab__*test5*.h5"))]
    assert trials
    for tr in trials:
        det = bench.kinetrack_ics(tr)
        # Straight walks: every reference contact found (the walk has a step or two more than
        # the reference bout), cadence within 3 %.
        assert gait_eval.match_count(det, tr["ref_ic_time_s"]) == len(tr["ref_ic_time_s"])
        cad = gait_eval.cadence_errors_pct(det, tr["ref_bout_start_s"], tr["ref_bout_end_s"], tr["ref_bout_cadence_spm"])
        assert np.all(cad < 3.0)
