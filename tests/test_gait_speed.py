"""Walking speed and stride length per bout and per day (issue 5) from step-and-heading step
lengths, against a simulated trunk whose vertical excursion per step is the inverted-pendulum
geometry of a known step length (so the truth is the walk's own step length × cadence).

This checks the wiring (contacts → steps → excursion → lengths → bouts → days) against truth;
how well the pendulum model itself fits real walking is measured on the Mobilise-D lab trials
by `kinetrack bench position` (docs/position.md)."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.analyse import gait
from kinetrack.analyse.activity import analyse_arrays
from kinetrack.analyse.summary import DICTIONARY, daily_summary

G = 9.80665
K = float(_core.pdr_default_params()["k_factor"])  # the core's default pendulum factor
HEIGHT_M = 0.95


def pendulum_excursion(step_m: float, l_m: float = HEIGHT_M, k: float = K) -> float:
    """h with k · 2√(2 l h − h²) = step (Zijlstra & Hof's relation solved for h)."""
    half = step_m / (2 * k)
    return l_m - np.sqrt(l_m * l_m - half * half)


def walk_recording(bouts, rest_s=20.0, rate_hz=100.0, seed=0):
    """Rest, then each bout (duration_s, cadence_spm, step_m) followed by rest; sensor z up.
    The trunk signal is the patient simulator's (vertical oscillation at the step frequency with
    a sharp heel-strike harmonic, forward sway, pelvis rotation) with its vertical amplitude set
    so that the height's peak-to-peak per step is the pendulum excursion of `step_m`."""
    rng = np.random.default_rng(seed)
    total = rest_s + sum(d + rest_s for d, _, _ in bouts)
    t = np.arange(0.0, total, 1.0 / rate_hz)
    acc = np.zeros((len(t), 3))
    gyr = np.zeros((len(t), 3))
    truth = []
    start = rest_s
    for dur, cadence, step_m in bouts:
        f = cadence / 60.0
        w = 2 * np.pi * f
        m = (t >= start) & (t < start + dur)
        s = t[m] - start
        env = np.clip(np.minimum(s, dur - s) / 1.0, 0.0, 1.0)
        phase = w * s
        # z = −A cos φ − B cos 2φ (B < A / 4): peak-to-peak 2A; acceleration = −z̈.
        a_amp = 0.5 * pendulum_excursion(step_m)
        acc[m, 2] += env * a_amp * w * w * (np.cos(phase) + 0.5 * np.cos(2 * phase))
        acc[m, 0] += env * 1.0 * np.sin(phase)
        gyr[m, 2] += env * 0.3 * np.sin(phase / 2)
        gyr[m, 0] += env * 0.15 * np.sin(phase / 2)
        truth.append({"start_s": start, "duration_s": dur, "speed_m_s": step_m * f, "stride_m": 2 * step_m})
        start += dur + rest_s
    acc[:, 2] += G
    acc += rng.normal(0.0, 0.02, acc.shape)
    gyr += rng.normal(0.0, 0.003, gyr.shape)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    return t, acc, gyr, quat, truth


BOUTS = [(60.0, 110.0, 0.70), (25.0, 95.0, 0.55), (45.0, 100.0, 0.45)]


@pytest.fixture(scope="module")
def walks():
    t, acc, gyr, quat, truth = walk_recording(BOUTS)
    return t, acc, gyr, quat, truth, analyse_arrays(t, acc, gyr, quat, sensor_height_m=HEIGHT_M)


def test_bout_speed_and_stride_length_match_the_simulated_walk(walks):
    *_, truth, r = walks
    b = r.bouts
    assert len(b["start_s"]) == len(truth)
    for k, tr in enumerate(truth):
        # The 1 Hz high-pass passes the 1.6–1.8 Hz bounce at 96–99 % (step length ∝ √h: ≤ 2 %);
        # the faded first and last second of each bout shortens its outer steps.
        assert b["walking_speed_m_s"][k] == pytest.approx(tr["speed_m_s"], rel=0.03), k
        assert b["stride_length_m"][k] == pytest.approx(tr["stride_m"], rel=0.03), k
        assert b["distance_m"][k] == pytest.approx(b["walking_speed_m_s"][k] * b["duration_s"][k], rel=1e-12)
    assert r.params["sensor_height_m"] == HEIGHT_M and not r.params["sensor_height_assumed"]


def test_daily_walking_speed_aggregates(walks):
    *_, truth, r = walks
    row = daily_summary(r)[0]
    assert set(row) == set(DICTIONARY)
    long_ = [tr for tr in truth if tr["duration_s"] > 30]
    mid = [tr for tr in truth if 10 < tr["duration_s"] <= 30]
    assert row["ws_30_avg"] == pytest.approx(np.mean([tr["speed_m_s"] for tr in long_]), rel=0.03)
    assert row["ws_30_p90"] == pytest.approx(np.percentile([tr["speed_m_s"] for tr in long_], 90), rel=0.03)
    assert row["ws_1030_avg"] == pytest.approx(mid[0]["speed_m_s"], rel=0.03)
    assert row["ws_all_avg"] == pytest.approx(np.mean([tr["speed_m_s"] for tr in truth]), rel=0.03)
    assert row["stride_length_30_avg"] == pytest.approx(np.mean([tr["stride_m"] for tr in long_]), rel=0.03)
    walked = sum(tr["speed_m_s"] * tr["duration_s"] for tr in truth)
    # Bouts run first to last detected contact: less than the faded-in/out segment.
    assert 0.85 * walked < row["walking_distance_m"] <= 1.02 * walked


def test_chunked_equals_one_run(walks):
    t, acc, gyr, quat, _, whole = walks
    chunked = analyse_arrays(t, acc, gyr, quat, chunk_rows=3000, sensor_height_m=HEIGHT_M)
    np.testing.assert_allclose(chunked.steps["step_end_s"], whole.steps["step_end_s"])
    np.testing.assert_allclose(chunked.steps["step_length_m"], whole.steps["step_length_m"], rtol=1e-6)
    np.testing.assert_allclose(chunked.bouts["walking_speed_m_s"], whole.bouts["walking_speed_m_s"], rtol=1e-6)


def test_unknown_sensor_height_is_assumed_and_said(walks):
    t, acc, gyr, quat, _, known = walks
    r = analyse_arrays(t, acc, gyr, quat)
    assert r.params["sensor_height_assumed"] and r.params["sensor_height_m"] == gait.DEFAULT_SENSOR_HEIGHT_M
    # Same excursions, shorter pendulum: lengths scale by about √(0.93 / 0.95).
    ratio = r.bouts["stride_length_m"] / known.bouts["stride_length_m"]
    np.testing.assert_allclose(ratio, np.sqrt(gait.DEFAULT_SENSOR_HEIGHT_M / HEIGHT_M), rtol=0.01)


def test_bout_distance_is_the_sum_of_its_steps():
    bouts = {"start_s": np.array([0.0, 10.0, 30.0]), "end_s": np.array([4.0, 12.0, 31.0])}
    steps = {
        "step_start_s": np.array([0.0, 1.0, 2.0, 3.0, 10.0, 11.0]),
        "step_end_s": np.array([1.0, 2.0, 3.0, 4.0, 11.0, 12.0]),
        "step_length_m": np.array([0.5, 0.6, 0.7, 0.6, 0.3, 0.5]),
    }
    out = gait.bout_distance_speed(bouts, steps)
    np.testing.assert_allclose(out["distance_m"][:2], [2.4, 0.8])
    np.testing.assert_allclose(out["walking_speed_m_s"][:2], [0.6, 0.4])
    np.testing.assert_allclose(out["stride_length_m"][:2], [1.2, 0.8])
    np.testing.assert_array_equal(out["n_length_steps"], [4, 2, 0])
    # A bout without step lengths (all its contact gaps were pauses) has no speed, not zero.
    assert np.isnan(out["walking_speed_m_s"][2]) and np.isnan(out["distance_m"][2])


def test_steps_at_the_accelerometer_range_are_counted_per_bout_and_day(walks):
    t, acc, gyr, quat, truth, r = walks
    assert np.all(r.bouts["n_clipped_steps"] == 0)  # range unknown: nothing flagged
    # A range just above the walk's largest |specific force| on one axis flags only the steps
    # that contain that peak; a range far below flags every step with a length.
    peak = float(np.max(np.abs(acc)))
    r_low = analyse_arrays(
        t, np.clip(acc, -0.9 * peak, 0.9 * peak), gyr, quat, sensor_height_m=HEIGHT_M, acc_range_m_s2=0.9 * peak
    )
    n_low = r_low.bouts["n_clipped_steps"]
    assert n_low.sum() > 0 and np.all(n_low <= r_low.bouts["n_length_steps"])
    day = daily_summary(r_low)[0]
    assert day["steps_clipped"] == int(n_low.sum())
    r_high = analyse_arrays(t, acc, gyr, quat, sensor_height_m=HEIGHT_M, acc_range_m_s2=2.0 * peak)
    assert r_high.bouts["n_clipped_steps"].sum() == 0
    assert daily_summary(r_high)[0]["steps_clipped"] == 0


def test_a_day_without_step_lengths_walked_an_unknown_distance():
    t = np.arange(0.0, 600.0, 0.01)
    acc = np.tile([0.0, 0.0, G], (len(t), 1)) + np.random.default_rng(1).normal(0, 0.02, (len(t), 3))
    gyr = np.zeros((len(t), 3))
    day = daily_summary(analyse_arrays(t, acc, gyr, np.tile([1.0, 0, 0, 0], (len(t), 1))))[0]
    assert np.isnan(day["walking_distance_m"]) and day["steps_clipped"] == 0


def test_the_patient_simulator_walks_at_the_planned_speed():
    """`sim.patient.render_day` bounces the trunk by the pendulum excursion of its planned step
    length, so the measured bout speed follows the plan's speed (a declining patient slows)."""
    from kinetrack.sim.patient import SENSOR_HEIGHT_M, plan_days, render_day

    for speed_scale in (1.0, 0.7):
        plan = plan_days(1, seed=2, day_fraction=0.02)[0]
        for s in plan.segments:
            s.speed_m_s *= speed_scale
        d = render_day(plan, seed=2)
        planned = np.mean([s.speed_m_s for s in plan.segments if s.kind == "walking"])
        r = analyse_arrays(d.time_s, d.acc_m_s2, d.gyr_rad_s, d.quat, sensor_height_m=SENSOR_HEIGHT_M)
        ws = r.bouts["walking_speed_m_s"][r.bouts["duration_s"] > 10]
        assert len(ws) and np.nanmedian(ws) == pytest.approx(planned, rel=0.03), (speed_scale, ws, planned)


def _turning_walk(rate_hz=100.0):
    """A 120-s walk whose heading makes 90° turns (2 s each) at 30, 60 and 90 s; sensor z up."""
    t, acc, gyr, quat, _ = walk_recording([(100.0, 108.0, 0.65)], rest_s=10.0, rate_hz=rate_hz)
    for c in (40.0, 70.0, 100.0):
        m = np.abs(t - c) < 1.0
        gyr[m, 2] += np.deg2rad(90.0) / 2.0 * (1 + np.cos(np.pi * (t[m] - c)))
    return t, acc, gyr, quat


def test_turns_are_counted_per_bout_and_day_and_chunked_equals_one_run():
    t, acc, gyr, quat = _turning_walk()
    whole = analyse_arrays(t, acc, gyr, quat, sensor_height_m=HEIGHT_M)
    long_bout = int(np.argmax(whole.bouts["duration_s"]))
    assert whole.bouts["n_turns"][long_bout] == 3
    assert whole.bouts["turn_angle_mean_deg"][long_bout] == pytest.approx(90.0, abs=5.0)
    day = daily_summary(whole)[0]
    assert day["wb_turns"] == 3 and day["turn_angle_avg_deg"] == pytest.approx(90.0, abs=5.0)
    chunked = analyse_arrays(t, acc, gyr, quat, chunk_rows=2500, sensor_height_m=HEIGHT_M)
    np.testing.assert_allclose(chunked.turns["start_s"], whole.turns["start_s"], atol=0.02)
    np.testing.assert_allclose(chunked.turns["angle_deg"], whole.turns["angle_deg"], rtol=0.01)


def test_turns_per_bout_refuses_nan_and_reversed_times():
    from kinetrack import _core

    ok = _core.turns_per_bout([1.0, 12.0], [3.0, 13.0], [90.0, -100.0], [0.0, 10.0], [5.0, 20.0])
    np.testing.assert_array_equal(ok["n_turns"], [1, 1])
    np.testing.assert_array_equal(ok["turn_angle_mean_deg"], [90.0, 100.0])
    with pytest.raises(_core.CoreError, match="turn 1.*finite"):
        _core.turns_per_bout([1.0, np.nan], [3.0, 13.0], [90.0, 90.0], [0.0], [20.0])
    with pytest.raises(_core.CoreError, match="turn 0.*finite"):
        _core.turns_per_bout([1.0], [3.0], [np.nan], [0.0], [20.0])
    with pytest.raises(_core.CoreError, match=r"turn 0 ends \(1 s\) before it starts \(3 s\)"):
        _core.turns_per_bout([3.0], [1.0], [90.0], [0.0], [20.0])
    with pytest.raises(_core.CoreError, match="bout 0.*finite"):
        _core.turns_per_bout([1.0], [3.0], [90.0], [np.nan], [20.0])
    with pytest.raises(_core.CoreError, match="bout 1 ends"):
        _core.turns_per_bout([1.0], [3.0], [90.0], [0.0, 30.0], [20.0, 25.0])
