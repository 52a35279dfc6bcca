"""Daily summaries against the simulated patient's ground truth, incl. a non-wear day and a
day with a gap."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kinetrack.analyse.activity import analyse_arrays
from kinetrack.analyse.summary import DICTIONARY, daily_summary, person_summary
from kinetrack.sim.patient import plan_days, render_day


@pytest.fixture(scope="module")
def day_with_nonwear():
    plan = plan_days(1, seed=1, nonwear_day=0)[0]
    d = render_day(plan, rate_hz=25.0, seed=1)
    r = analyse_arrays(d.time_s, d.acc_m_s2, d.gyr_rad_s, d.quat)
    return plan.truth(), daily_summary(r)[0], d, r


@pytest.mark.slow
def test_daily_times_match_truth(day_with_nonwear):
    truth, row, _, _ = day_with_nonwear
    assert set(row) == set(DICTIONARY)
    assert row["nonwear_h"] == pytest.approx(truth["nonwear_h"], abs=0.5)  # 15-min blocks
    assert row["sitting_h"] == pytest.approx(truth["sitting_h"], rel=0.03)
    assert row["standing_h"] == pytest.approx(truth["standing_h"], rel=0.1)
    assert row["lying_h"] == pytest.approx(
        truth["lying_h"], abs=0.5
    )  # the table counts as lying until its block is non-wear
    assert row["steps"] == pytest.approx(truth["steps"], rel=0.03)
    assert row["walking_min"] == pytest.approx(truth["walking_min"], rel=0.05)
    assert row["cadence_30_avg"] == pytest.approx(truth["cadence_spm"], rel=0.01)
    assert row["wear_h"] + row["nonwear_h"] == pytest.approx(24.0, abs=0.01)
    assert not row["valid_day"] or row["wear_h"] >= 16


def test_a_day_with_a_gap_and_a_short_day():
    plans = plan_days(2, seed=2, day_fraction=0.05)
    parts = [render_day(p, rate_hz=25.0, seed=2) for p in plans]
    t = np.concatenate([d.time_s for d in parts])
    a = np.concatenate([d.acc_m_s2 for d in parts])
    g = np.concatenate([d.gyr_rad_s for d in parts])
    q = np.concatenate([d.quat for d in parts])
    keep = (t < 1000.0) | (t > 2000.0)  # a 1000-s hole in day 0
    r = analyse_arrays(t[keep], a[keep], g[keep], q[keep], chunk_rows=20000)
    rows = daily_summary(r)
    assert [x["day"] for x in rows] == [0, 1]
    # Compressed days are far shorter than 16 h: never valid, and the person summary says so.
    assert not any(x["valid_day"] for x in rows)
    assert (
        rows[0]["wear_h"] <= (plans[0].segments[-1].start_s + plans[0].segments[-1].duration_s - 1000.0) / 3600.0 + 0.01
    )
    truth_steps = [p.truth()["steps"] for p in plans]
    assert rows[1]["steps"] == pytest.approx(truth_steps[1], rel=0.05)
    person = person_summary(rows)
    assert person["n_days"] == 2 and person["n_valid_days"] == 0
    assert np.isnan(person["steps_mean"])


def test_a_recording_with_no_wear():
    from kinetrack.sim.patient import DayPlan, Segment

    plan = DayPlan(0, [Segment(0.0, 3 * 3600.0, "nonwear")])
    d = render_day(plan, rate_hz=5.0, seed=4)
    r = analyse_arrays(d.time_s, d.acc_m_s2, d.gyr_rad_s, d.quat)
    row = daily_summary(r)[0]
    assert row["wear_h"] == 0.0 and row["nonwear_h"] == pytest.approx(3.0)
    assert row["steps"] == 0 and row["wb_count"] == 0
    assert row["lying_h"] == row["sitting_h"] == row["standing_h"] == 0.0
    assert not row["valid_day"] and np.isnan(row["enmo_mean_mg"])


def test_epochs_chunked_at_any_size_equal_one_run():
    """ENMO, posture and non-wear epochs do not depend on where the chunks are cut (chunks
    shorter than an epoch, cuts on and off epoch boundaries)."""
    from kinetrack.analyse.activity import ActivityAnalyzer

    plan = plan_days(1, seed=3, day_fraction=0.05)[0]
    d = render_day(plan, rate_hz=25.0, seed=3, window_s=(1500.0, 3300.0))
    one = analyse_arrays(d.time_s, d.acc_m_s2, d.gyr_rad_s, d.quat, chunk_rows=len(d.time_s))
    rng = np.random.default_rng(0)
    an = ActivityAnalyzer()
    s = 0
    while s < len(d.time_s):
        n = int(rng.choice([1, 2, 7, 60, 125, 126, 400, 3000]))
        sl = slice(s, s + n)
        an.add(d.time_s[sl], d.acc_m_s2[sl], d.gyr_rad_s[sl], d.quat[sl])
        s += n
    chunked = an.finish()
    for part in ("enmo", "posture"):
        a, b = getattr(one, part), getattr(chunked, part)
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{part}.{k}")
    for k in one.transitions:  # timed on the fine inclination grid, also chunked
        np.testing.assert_array_equal(one.transitions[k], chunked.transitions[k], err_msg=k)
    assert len(one.enmo["index"]) == 360 and len(one.transitions["start_s"]) > 0


def test_patient_day_motion_is_kinematically_consistent():
    """The emulator's patient day: gyro = the orientation's own rate, the fall is an impact
    beyond the thesis part's ±1.7 g, sit-to-stand transitions last what their events say."""
    from kinetrack.sim import rotation, scenario

    m = scenario("patient-day", day_fraction=0.005, rate_hz=100.0)
    q, dt = m.quat, 1.0 / m.rate_hz
    rate = 2.0 * rotation.qmul(rotation.qconj(q[1:-1]), (q[2:] - q[:-2]) / (2.0 * dt))[:, 1:]
    assert np.percentile(np.linalg.norm(rate - m.gyr_rad_s[1:-1], axis=1), 99) < 1e-3
    (fall,) = [e for e in m.events if e["type"] == "fall"]
    near = np.abs(m.time_s - fall["impact_time_s"]) < 0.2
    assert np.linalg.norm(m.acc_m_s2[near], axis=1).max() > 3 * 9.80665
    lying_after = m.labels[(m.time_s > fall["time_s"] + 2) & (m.time_s < fall["time_s"] + 10)]
    assert set(lying_after) == {"lying"}
    s2s = [e for e in m.events if e["type"] == "sit_to_stand"]
    assert s2s and all(0.5 < e["duration_s"] <= 3.0 for e in s2s)
    for e in s2s:  # sitting (or getting up from lying) before, standing (or walking) after
        before = m.labels[np.searchsorted(m.time_s, e["time_s"] - 0.05)]
        after = m.labels[np.searchsorted(m.time_s, e["time_s"] + e["duration_s"] + 0.05)]
        during = m.labels[np.searchsorted(m.time_s, e["time_s"] + 0.5 * e["duration_s"])]
        assert before in ("sitting", "transition") and during == "transition", e
        assert after in ("standing", "walking"), e
    steps = [e for e in m.events if e["type"] == "step"]
    walking = np.mean(m.labels == "walking") * m.duration_s
    assert len(steps) == pytest.approx(walking * m.options["cadence_spm"] / 60.0, rel=0.1)


def _resume_recording():
    """Lying, sitting, two walks (the first with a 90° turn added to the yaw rate), 93 min
    off the body, lying down at the end: every part of the analyzer's state is in use."""
    from kinetrack.sim.patient import DayPlan, Segment

    segs, t = [], 0.0
    for kind, dur, kw in [
        ("lying", 120, {}),
        ("sitting", 200, {}),
        ("standing", 30, {}),
        ("walking", 150, {"cadence_spm": 105, "speed_m_s": 1.0}),
        ("standing", 20, {}),
        ("sitting", 100, {}),
        ("nonwear", 5600, {}),
        ("sitting", 100, {}),
        ("standing", 20, {}),
        ("walking", 100, {"cadence_spm": 100, "speed_m_s": 0.9}),
        ("lying", 300, {}),
    ]:
        segs.append(Segment(t, dur, kind, **kw))
        t += dur
    d = render_day(DayPlan(0, segs, 105.0, 1.0), rate_hz=25.0, seed=5, day_length_s=t)
    gyr = d.gyr_rad_s.copy()
    u = (d.time_s - 420.0) / 2.0
    inside = np.abs(u) < 0.5
    gyr[inside, 2] += np.deg2rad(90.0) / 2.0 * (1.0 + np.cos(2.0 * np.pi * u[inside]))
    return d.time_s, d.acc_m_s2, gyr, d.quat


# Step lengths come from a 1 Hz high-pass over the buffer around each step, and turns from a
# uniform grid anchored at the buffer's first sample; a chunked run works on other buffers than
# one call, so these (and the bout figures summed from them) agree to rounding on uniformly
# sampled data, not bit for bit. Everything else is exact.
_ROUNDING = {
    ("steps", "step_length_m"),
    ("bouts", "distance_m"),
    ("bouts", "walking_speed_m_s"),
    ("bouts", "stride_length_m"),
    ("bouts", "turn_duration_mean_s"),
    ("bouts", "turn_angle_mean_deg"),
    ("turns", "start_s"),
    ("turns", "end_s"),
    ("turns", "duration_s"),
    ("turns", "angle_deg"),
    ("turns", "peak_rate_deg_s"),
}


def _assert_same_result(a, b):
    for part in ("enmo", "posture", "transitions", "bouts", "nonwear_blocks", "steps", "turns"):
        x, y = getattr(a, part), getattr(b, part)
        assert sorted(x) == sorted(y), part
        for k in x:
            assert np.asarray(x[k]).dtype == np.asarray(y[k]).dtype, f"{part}.{k}"
            if (part, k) in _ROUNDING:
                np.testing.assert_allclose(x[k], y[k], rtol=1e-9, err_msg=f"{part}.{k}")
            else:
                np.testing.assert_array_equal(x[k], y[k], err_msg=f"{part}.{k}")
    np.testing.assert_array_equal(a.ic_time_s, b.ic_time_s)
    assert a.params == b.params


def test_analyzer_resumed_from_saved_state_equals_one_run(tmp_path):
    """Analyse part, save the state (np.savez, no pickle), restore into a fresh analyzer,
    analyse the rest: every output column equals one straight run of the whole recording in a
    single call. Saved mid-walk, mid-epoch (chunks of 3333 rows at 25 Hz) and again during the
    non-wear."""
    from kinetrack.analyse.activity import ActivityAnalyzer

    t, a, g, q = _resume_recording()
    chunks = [slice(s, s + 3333) for s in range(0, len(t), 3333)]
    straight = ActivityAnalyzer()  # one run: the whole recording in one call
    straight.add(t, a, g, q)
    one = straight.finish()
    assert len(one.bouts["start_s"]) == 2 and len(one.turns["start_s"]) == 1
    assert one.nonwear_blocks["nonwear"].any() and len(one.transitions["start_s"]) > 3
    assert 350.0 < t[chunks[2].stop] < 500.0  # the first save falls inside the first walk
    lie = one.transitions["start_s"][-1]
    assert one.transitions["end_s"][-1] > lie and lie + 4.0 < t[chunks[48].stop] < lie + 200.0

    an = ActivityAnalyzer()
    for i, sl in enumerate(chunks):
        an.add(t[sl], a[sl], g[sl], q[sl])
        if i == 2:
            np.savez(tmp_path / "state.npz", **an.get_state())
            an = ActivityAnalyzer()
            with np.load(tmp_path / "state.npz") as saved:  # allow_pickle=False
                an.set_state(saved)
        elif i in (25, 48):  # t ≈ 3470 s, off the body; ≈ 6530 s, after lying down (a refined transition)
            state = an.get_state()
            an = ActivityAnalyzer()
            an.set_state(state)
    _assert_same_result(one, an.finish())


def test_analyzer_state_refused_when_it_does_not_fit():
    from kinetrack.analyse.activity import ActivityAnalyzer
    from kinetrack.errors import KinetrackError

    t, a, g, q = _resume_recording()
    n = 20000  # 800 s: the first gait window (to 600 s, decided at 610 s) has steps
    an = ActivityAnalyzer()
    an.add(t[:n], a[:n], g[:n], q[:n])
    state = an.get_state()
    with pytest.raises(KinetrackError, match=r"different parameters \(sensor_height_m\)"):
        ActivityAnalyzer(sensor_height_m=1.0).set_state(state)
    with pytest.raises(KinetrackError, match=r"different parameters \(posture\)"):
        ActivityAnalyzer(upright_axis=(1.0, 0.0, 0.0)).set_state(state)
    fresh = ActivityAnalyzer()
    with pytest.raises(KinetrackError, match="not an ActivityAnalyzer state"):
        fresh.set_state({**state, "format": np.array("something else")})
    with pytest.raises(KinetrackError, match="has no 'gait_ctx.q'"):
        fresh.set_state({k: v for k, v in state.items() if k != "gait_ctx.q"})
    with pytest.raises(KinetrackError, match="epoch_tail.a has shape"):
        fresh.set_state({**state, "epoch_tail.a": state["epoch_tail.a"][:, :2]})
    nw = json.loads(str(state["nonwear_json"]))
    nw["n"] = nw["n"][:-1]
    with pytest.raises(KinetrackError, match="non-wear state.*one entry per block"):
        fresh.set_state({**state, "nonwear_json": np.array(json.dumps(nw))})
    with pytest.raises(KinetrackError, match="steps: columns"):
        fresh.set_state({**state, "steps.step_end_s": state["steps.step_end_s"][:-1]})
    with pytest.raises(KinetrackError, match="mapping"):
        fresh.set_state(42)
    # A refused state leaves the analyzer as it was: the good one still resumes it exactly.
    fresh.set_state(state)
    fresh.add(t[n:], a[n:], g[n:], q[n:])
    an.add(t[n:], a[n:], g[n:], q[n:])
    _assert_same_result(an.finish(), fresh.finish())


def test_nonwear_accumulator_state_round_trip():
    """The core accumulator's state through JSON: resumed equals one run; a broken state is a
    CoreError naming the problem."""
    from kinetrack import _core

    t = np.arange(0.0, 3 * 3600.0, 2.0)
    a = np.zeros((len(t), 3))
    a[:, 2] = 9.80665
    worn = (t < 1800.0) | (t > 8000.0)
    a[worn] += 0.3 * np.sin(1.3 * t[worn])[:, None]  # moving on every axis
    whole = _core.NonwearAccumulator()
    whole.add(t, a)
    first = _core.NonwearAccumulator()
    first.add(t[:2000], a[:2000])
    resumed = _core.NonwearAccumulator()
    resumed.set_state(json.loads(json.dumps(first.get_state())))
    resumed.add(t[2000:], a[2000:])
    for x, y in zip(whole.result(), resumed.result()):
        np.testing.assert_array_equal(x, y)
    assert whole.result()[2].any() and not whole.result()[2].all()
    bad = first.get_state()
    bad["index"] = bad["index"][::-1]
    with pytest.raises(_core.CoreError, match="is not after"):
        resumed.set_state(bad)
    with pytest.raises(_core.CoreError, match="does not fit NonwearAccumulator"):
        resumed.set_state({"index": [0]})
    assert resumed.params()["block_s"] == 900.0


def test_a_refused_chunk_leaves_the_analyzer_as_it_was():
    """A chunk with a NaN, a wrong shape or time going backwards is refused before anything
    of it is kept; the corrected chunk is then accepted and the result equals one run."""
    from kinetrack.analyse.activity import ActivityAnalyzer
    from kinetrack.errors import KinetrackError

    t, a, g, q = _resume_recording()
    one = ActivityAnalyzer()
    one.add(t, a, g, q)
    want = one.finish()
    an = ActivityAnalyzer()
    half = len(t) // 2
    an.add(t[:half], a[:half], g[:half], q[:half])
    before = an.get_state()
    rest = slice(half, None)
    bad_a = a[rest].copy()
    bad_a[1958] = np.nan
    bad_t = t[rest].copy()
    bad_t[500] = bad_t[499]
    for args, msg in (
        ((t[rest], bad_a, g[rest], q[rest]), "acc_m_s2 row 1958 is not finite"),
        ((t[rest], a[rest], g[rest], q[rest][:, :3]), "quat has shape"),
        ((bad_t, a[rest], g[rest], q[rest]), "time goes backwards or repeats at sample 500"),
    ):
        with pytest.raises(KinetrackError, match=msg):
            an.add(*args)
        after = an.get_state()
        assert after.keys() == before.keys()
        assert all(np.array_equal(after[k], before[k]) for k in before)
    an.add(t[rest], a[rest], g[rest], q[rest])
    _assert_same_result(want, an.finish())
