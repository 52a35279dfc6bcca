"""Initial contacts and walking bouts against simulator ground truth and the mobgap lab trials."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.analyse import gait
from kinetrack.analyse.activity import analyse_arrays
from kinetrack.evaluation import gait_scoring as gait_eval
from kinetrack.sim import thesis_device
from kinetrack.sim.patient import DayPlan, Segment, render_day


def _walk_day(cadence=100.0, walk_s=120.0, seed=0):
    plan = DayPlan(
        0,
        [
            Segment(0.0, 30.0, "standing"),
            Segment(30.0, walk_s, "walking", cadence_spm=cadence, speed_m_s=1.0),
            Segment(30.0 + walk_s, 60.0, "sitting"),
        ],
        cadence,
        1.0,
    )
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
    t, a, g, idx = thesis_device.reduce(d.time_s, d.acc_m_s2, d.gyr_rad_s, seed=1)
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
    # Not found: NaN per bout (so a real error ≥ 100 % stays a found bout), 100 % in the MARE.
    assert np.isnan(gait_eval.cadence_errors_pct([0.0], [0.0], [1.5], [120.0])[0])
    assert gait_eval.cadence_mare_pct([np.nan, 150.0, 2.0]) == pytest.approx(84.0)


def test_bout_cadence_is_the_mean_stride_cadence():
    # Steps 0.5 s, one 1.5-s step: strides 1.0, 2.0, 2.0, 1.0 → mean(120, 60, 60, 120) = 90 spm,
    # where 60 / median step would say 120 and 60 / mean step 92.3.
    t = [0.0, 0.5, 1.0, 2.5, 3.0, 3.5]
    assert gait_eval.bout_cadence_spm(t, 0.0, 3.5) == pytest.approx(90.0)


def test_steps_are_the_bout_contacts_without_the_terminal_one():
    walk = list(np.arange(10) * 0.5)  # one bout of 10 contacts
    shuffle = [20.0, 20.5, 21.0]  # 1 stride: not a walking bout
    steps = gait_eval.bout_steps_s(walk + shuffle)
    np.testing.assert_allclose(steps, walk[:-1])
    assert gait_eval.step_count_error_pct(steps, walk[:-1]) == 0.0
    assert len(gait_eval.bout_steps_s([])) == 0


@pytest.mark.slow
def test_reference_definitions_reproduce_the_reference(data_root):
    """The scoring rules applied to the reference's own contacts give the reference's values:
    each reference bout runs from its first to its last contact, and the bout cadence equals
    the INDIP `Cadence` to 0.01 spm on 5 of the 8 healthy bouts and within 1.6 spm on all (one
    starts with two reference contacts 10 ms apart, a pair the INDIP does not treat as a step).
    60 / median step time is off by up to 7.9 % on the same contacts."""
    import h5py

    files = sorted((data_root / "reference-trials").glob("mobgap-lab__ha001*.h5"))
    assert len(files) == 3
    exact, n = 0, 0
    for f in files:
        with h5py.File(f, "r") as h:
            ic = h["ref_ic_time_s"][()]
            starts, ends, cad = (h[k][()] for k in ("ref_bout_start_s", "ref_bout_end_s", "ref_bout_cadence_spm"))
        for s, e, c in zip(starts, ends, cad):
            inside = ic[(ic >= s - 1e-9) & (ic <= e + 1e-9)]
            assert inside[0] == pytest.approx(s) and inside[-1] == pytest.approx(e)
            err = abs(gait_eval.bout_cadence_spm(inside, s, e, tol_s=0.0) - c)
            assert err < 1.6, (f.name, s, err)
            exact += err < 0.01
            n += 1
    assert (exact, n) == (5, 8)


@pytest.mark.slow
def test_mobgap_lab_trials_against_the_reference(data_root):
    from kinetrack.bench import gait as bench

    trials = [bench.load_trial(p) for p in sorted((data_root / "reference-trials").glob("mobgap-lab__*test5*.h5"))]
    assert trials
    for tr in trials:
        det = bench.kinetrack_ics(tr)
        # Straight walks: every reference contact found; the walk's terminal contact is not a
        # reference step, so the steps by the reference's definition are exactly its contacts;
        # cadence within 1.5 %.
        assert gait_eval.match_count(det, tr["ref_ic_time_s"]) == len(tr["ref_ic_time_s"])
        steps = gait_eval.bout_steps_s(det)
        assert gait_eval.match_count(steps, tr["ref_ic_time_s"]) == len(steps) == len(tr["ref_ic_time_s"])
        cad = gait_eval.cadence_errors_pct(
            det, tr["ref_bout_start_s"], tr["ref_bout_end_s"], tr["ref_bout_cadence_spm"]
        )
        assert np.all(cad < 1.5)


def _turning_walk(turns, rate_hz=100.0, dur_s=60.0, tilt_deg=15.0, seed=0):
    """A trunk sensor tilted about its y axis on a walker whose heading follows raised-cosine
    turns (centre s, duration s, angle °), with 0.9-Hz trunk sway in yaw and step impacts."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(dur_s * rate_hz)) / rate_hz
    yaw_rate = np.deg2rad(12.0) * np.sin(2 * np.pi * 0.9 * t)
    for c, d, a in turns:
        m = np.abs(t - c) < d / 2
        yaw_rate[m] += np.deg2rad(a / d * (1 + np.cos(2 * np.pi * (t[m] - c) / d)))
    th = np.deg2rad(tilt_deg)
    # Sensor axes in the body frame: rotated by th about y; vectors body → sensor by R^T.
    rt = np.array([[np.cos(th), 0, -np.sin(th)], [0, 1, 0], [np.sin(th), 0, np.cos(th)]])
    gyr_body = np.c_[np.zeros_like(t), np.zeros_like(t), yaw_rate]
    acc_body = np.c_[0.5 * np.sin(2 * np.pi * 1.8 * t), np.zeros_like(t), 9.81 + 1.5 * np.cos(2 * np.pi * 1.8 * t)]
    gyr = gyr_body @ rt.T + rng.normal(0, 0.005, (len(t), 3))
    acc = acc_body @ rt.T + rng.normal(0, 0.05, (len(t), 3))
    return t, acc, gyr


def test_turns_of_a_simulated_walk_with_estimated_orientation():
    truth = [(10.0, 2.0, 90.0), (25.0, 3.0, -180.0), (45.0, 1.5, 60.0)]
    t, acc, gyr = _turning_walk(truth + [(35.0, 4.0, 20.0)])  # the 20° drift is no turn
    from kinetrack.estimate.orientation import estimate_orientation

    q = estimate_orientation(t, acc, gyr)["quat"]
    found = _core.detect_turns(t, gyr, q)
    assert len(found["start_s"]) == 3
    for s, e, a, (c, d, want) in zip(found["start_s"], found["end_s"], found["angle_deg"], truth):
        assert abs((s + e) / 2 - c) < 0.3
        assert abs(a - want) < 0.05 * abs(want), (a, want)
    per = _core.turns_per_bout(found["start_s"], found["end_s"], found["angle_deg"], [0.0, 20.0], [20.0, 60.0])
    np.testing.assert_array_equal(per["n_turns"], [1, 2])
    assert per["turn_angle_mean_deg"][1] == pytest.approx(np.mean(np.abs(found["angle_deg"][1:])))
    with pytest.raises(_core.CoreError, match="unknown turn parameter"):
        _core.detect_turns(t, gyr, q, min_angle=45.0)
    with pytest.raises(_core.CoreError, match="deg/s"):
        _core.detect_turns(t, np.rad2deg(gyr), q)


@pytest.mark.slow
def test_turns_agree_with_mobgaps_el_gohary_on_the_lab_trials(data_root):
    """The peer (mobgap TdElGohary, same thresholds) on the daily-life trials: nearly every
    turn of one overlaps a turn of the other with the same direction."""
    import warnings

    import pandas as pd

    from kinetrack.bench import gait as bench
    from kinetrack.estimate.orientation import estimate_orientation

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from mobgap.turning import TdElGohary
        from mobgap.utils.conversions import to_body_frame
    for p in sorted((data_root / "reference-trials").glob("mobgap-lab__*test11*.h5")):
        tr = bench.load_trial(p)
        q = estimate_orientation(tr["time_s"], tr["acc_m_s2"], tr["gyr_rad_s"])["quat"]
        k = _core.detect_turns(tr["time_s"], tr["gyr_rad_s"], q)
        df = to_body_frame(
            pd.DataFrame(
                np.hstack([tr["acc_m_s2"], np.rad2deg(tr["gyr_rad_s"])]),
                columns=["acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z"],
            )
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = TdElGohary().detect(df, sampling_rate_hz=tr["rate_hz"]).turn_list_
        ms, me, ma = (
            m["start"].to_numpy() / tr["rate_hz"],
            m["end"].to_numpy() / tr["rate_hz"],
            m["angle_deg"].to_numpy(),
        )
        matched = sum(
            any(min(e, me[j]) - max(s, ms[j]) > 0 and np.sign(a) == np.sign(ma[j]) for j in range(len(ms)))
            for s, e, a in zip(k["start_s"], k["end_s"], k["angle_deg"])
        )
        assert len(ms) >= 10 and matched >= len(ms) - 1 and len(k["start_s"]) <= len(ms) + 2, (p.name, matched, len(ms))
