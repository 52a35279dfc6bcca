"""ZUPT navigation: closed-form cases, stance detection on simulated gait, smoothing, state
resume, and bad input. Truth: closed forms and the foot simulator (`kinetrack.sim.foot`)."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.bench.position import rigid_fit_2d
from kinetrack.estimate.position import estimate_position
from kinetrack.sim.foot import foot, stance_truth

G = 9.80665


def noisy(m, seed=0, gyr_sd=0.005, acc_sd=0.05):
    """(acc_m_s2, gyr_rad_s) with white sensor noise (the gyroscope's drawn first)."""
    rng = np.random.default_rng(seed)
    gyr = m.gyr_rad_s + gyr_sd * rng.standard_normal(m.gyr_rad_s.shape)
    acc = m.acc_m_s2 + acc_sd * rng.standard_normal(m.acc_m_s2.shape)
    return acc, gyr


def ate(est, ref):
    fit = rigid_fit_2d(est[:, :2], ref[:, :2])
    return float(np.sqrt(np.mean(np.sum((fit - ref[:, :2]) ** 2, axis=1))))


@pytest.fixture(scope="module", params=["walk", "run"])
def gait(request):
    m = foot(gait=request.param, seed=3, strides=20, turn_every=10, rate_hz=200.0)
    acc, gyr = noisy(m)
    return request.param, m, acc, gyr


def test_stationary_sensor_stays_at_the_origin():
    t = np.arange(0, 20, 0.01)
    rng = np.random.default_rng(1)
    gyr = 0.003 * rng.standard_normal((len(t), 3))
    acc = np.array([0.0, 0.0, G]) + 0.03 * rng.standard_normal((len(t), 3))
    res = estimate_position(t, acc, gyr, "foot")
    assert res.ok and res.stance.all()
    assert np.max(np.linalg.norm(res.pos_m, axis=1)) < 1e-3


def test_free_strapdown_follows_constant_acceleration_then_constant_velocity():
    # Still 1 s, then 0.5 m/s² along x for 2 s, then coasting at 1 m/s for 2 s; no stance after 1 s.
    t = np.arange(0, 5, 0.005)
    a_x = np.where((t > 1.0) & (t <= 3.0), 0.5, 0.0)
    acc = np.column_stack([a_x, np.zeros_like(t), np.full_like(t, G)])
    gyr = np.zeros_like(acc)
    stance = t <= 1.0
    out = _core.nav_zupt(t, acc, gyr, stance, stance, smooth=False)
    x_true = np.where(t <= 1, 0, np.where(t <= 3, 0.25 * (t - 1) ** 2, 1.0 + (t - 3)))
    assert np.max(np.abs(out["pos_m"][:, 0] - x_true)) < 5e-3
    assert abs(out["vel_m_s"][-1, 0] - 1.0) < 5e-3


def test_stance_detection_on_simulated_walking_and_running(gait):
    name, m, acc, gyr = gait
    truth = stance_truth(m)
    det = np.asarray(_core.nav_detect_stance(m.time_s, acc, gyr)["stance"])
    # Never zero velocity while the foot moves; most of each stance found; every stance found.
    assert np.mean(det & ~truth) < 0.005, name
    assert np.sum(det & truth) / np.sum(truth) > 0.6, name
    for a, b in m.options["stance_intervals_s"]:
        inside = (m.time_s > a) & (m.time_s < b)
        assert det[inside].any(), (name, a, b)


@pytest.mark.parametrize("method", ["zupt-stride", "zupt"])
def test_track_and_strides_match_the_simulated_truth(gait, method):
    name, m, acc, gyr = gait
    res = estimate_position(m.time_s, acc, gyr, "foot", method=method)
    assert ate(res.pos_m, m.pos_m) < 0.06, name
    for e in m.events:
        p0 = np.array([np.interp(e["time_s"], m.time_s, res.pos_m[:, i]) for i in range(2)])
        p1 = np.array([np.interp(e["end_s"], m.time_s, res.pos_m[:, i]) for i in range(2)])
        assert abs(np.linalg.norm(p1 - p0) - e["length_m"]) < 0.06, (name, method, e)


def test_smoother_is_no_worse_than_the_forward_filter(gait):
    name, m, acc, gyr = gait
    res = estimate_position(m.time_s, acc, gyr, "foot", method="zupt")
    causal = estimate_position(m.time_s, acc, gyr, "foot", method="zupt-causal")
    assert ate(res.pos_m, m.pos_m) <= ate(causal.pos_m, m.pos_m) + 1e-3, name


def test_foot_default_is_the_stride_wise_method_and_follows_the_truth_at_other_rates():
    # The same parameters at 60, 100 and 400 Hz, walking and running (sensor noise as above).
    # The simulator samples at ≥ 100 Hz; 60 Hz is every 4th sample of 240 Hz (its signals are
    # smooth, so that is exact sampling).
    for rate, step in ((60.0, 4), (100.0, 1), (400.0, 1)):
        for g in ("walk", "run"):
            m = foot(gait=g, seed=4, strides=12, turn_every=10, rate_hz=rate * step)
            acc, gyr = noisy(m, seed=1)
            t, acc, gyr, pos = m.time_s[::step], acc[::step], gyr[::step], m.pos_m[::step]
            res = estimate_position(t, acc, gyr, "foot")
            assert res.method == "zupt-stride" and res.ok
            assert ate(res.pos_m, pos) < 0.04, (rate, g, ate(res.pos_m, pos))
            est = [
                np.linalg.norm(
                    np.array(
                        [
                            np.interp(e["end_s"], t, res.pos_m[:, i]) - np.interp(e["time_s"], t, res.pos_m[:, i])
                            for i in range(2)
                        ]
                    )
                )
                for e in m.events
            ]
            err = np.array(est) - [e["length_m"] for e in m.events]
            assert np.mean(np.abs(err)) < 0.015, (rate, g, err)


def test_stride_wise_integration_closed_form_constant_velocity_swing():
    # Still 1 s; one 1 s swing at constant 1.2 m/s reached and left by 0.1 s ramps of ±12 m/s²;
    # still again. The swing covers exactly 1.2 * 0.9 = 1.08 m, and stance does not move.
    t = np.arange(1400) * 0.0025
    h = 0.00125  # boundaries between samples: 40 samples of each ramp
    a_x = np.where((t > 1.0 + h) & (t < 1.1 + h), 12.0, 0.0) + np.where((t > 1.9 + h) & (t < 2.0 + h), -12.0, 0.0)
    acc = np.column_stack([a_x, np.zeros_like(t), np.full_like(t, G)])
    gyr = np.zeros_like(acc)
    stance = (t < 1.0 + h) | (t > 2.0 + h)
    out = _core.nav_stride(t, acc, gyr, stance, stance)
    # Closed form outside the ramps: x = 0 before, 0.06 + 1.2 (t − 1.1) in the coast, 1.08 after.
    mid = (t > 1.2) & (t < 1.8)
    np.testing.assert_allclose(out["pos_m"][mid, 0], 0.06 + 1.2 * (t[mid] - 1.1 - h), atol=1e-3)
    np.testing.assert_allclose(out["pos_m"][t > 2.1, 0], 1.08, atol=1e-3)
    assert np.all(out["pos_m"][t < 1.0] == 0.0)
    np.testing.assert_allclose(out["vel_m_s"][mid, 0], 1.2, atol=2e-3)
    assert np.all(out["vel_m_s"][stance] == 0.0)


def test_resuming_from_saved_state_equals_running_straight_through():
    m = foot(gait="walk", seed=5, strides=6, turn_every=10, rate_hz=200.0)
    acc, gyr = noisy(m)
    d = _core.nav_detect_stance(m.time_s, acc, gyr)
    st, still = d["stance"], d["still"]
    args = (m.time_s, acc, gyr, st, still)
    a = _core.ZuptFilter(acc[0], np.zeros(3))
    straight = a.update_batch(*args)
    b = _core.ZuptFilter(acc[0], np.zeros(3))
    k = len(m.time_s) // 3
    first = b.update_batch(*(x[:k] for x in args))
    saved = b.get_state()
    c = _core.ZuptFilter(acc[0], np.zeros(3))
    c.set_state(saved)
    second = c.update_batch(*(x[k:] for x in args))
    joined = np.vstack([first["pos_m"], second["pos_m"]])
    np.testing.assert_array_equal(joined, straight["pos_m"])


def test_stride_integrator_resumed_from_saved_state_equals_one_batch_run():
    # 45 s of walking: a segment closes at the first stance after 30 s, inside the second chunk.
    m = foot(gait="walk", seed=6, strides=38, turn_every=10, rate_hz=200.0)
    acc, gyr = noisy(m, seed=2)
    d = _core.nav_detect_stance(m.time_s, acc, gyr)
    args = (m.time_s, acc, gyr, d["stance"], d["still"])
    straight = _core.nav_stride(*args)
    a = _core.StrideIntegrator()
    k = 2 * len(m.time_s) // 5
    first = a.push(*(x[:k] for x in args))
    assert len(first["pos_m"]) == 0  # nothing closed in the first 17 s
    b = _core.StrideIntegrator()
    b.set_state(a.get_state())
    second = b.push(*(x[k:] for x in args))
    assert 0 < len(second["pos_m"]) < len(m.time_s)
    rest = b.finish()
    joined = np.vstack([first["pos_m"], second["pos_m"], rest["pos_m"]])
    np.testing.assert_array_equal(joined, straight["pos_m"])
    assert ate(joined, m.pos_m) < 0.1


@pytest.fixture(scope="module")
def walk45():
    m = foot(gait="walk", seed=6, strides=38, turn_every=10, rate_hz=200.0)
    acc, gyr = noisy(m, seed=2)
    d = _core.nav_detect_stance(m.time_s, acc, gyr)
    return m, (m.time_s, acc, gyr, d["stance"], d["still"])


def test_stride_integrator_resumed_after_a_segment_closed_equals_one_batch_run(walk45):
    m, args = walk45
    straight = _core.nav_stride(*args)
    a = _core.StrideIntegrator()
    k = 4 * len(m.time_s) // 5  # 80 %: past the first segment's close (first stance after 30 s)
    first = a.push(*(x[:k] for x in args))
    assert 0 < len(first["pos_m"]) < k
    saved = a.get_state()
    assert saved["anchor"] is not None
    b = _core.StrideIntegrator()
    b.set_state(saved)
    second = b.push(*(x[k:] for x in args))
    rest = b.finish()
    joined = {key: np.vstack([first[key], second[key], rest[key]]) for key in ("pos_m", "quat")}
    np.testing.assert_array_equal(joined["pos_m"], straight["pos_m"])
    np.testing.assert_array_equal(joined["quat"], straight["quat"])


def test_a_failed_push_changes_nothing_and_the_good_data_then_gives_the_batch_result(walk45):
    m, args = walk45
    straight = _core.nav_stride(*args)
    k = int(np.searchsorted(m.time_s, 10.0))
    s = _core.StrideIntegrator()
    first = s.push(*(x[:k] for x in args))
    before = s.get_state()
    t, acc, gyr, st, still = (np.array(x[k:]) for x in args)
    j = int(np.searchsorted(t, 40.3))
    bad_t = t.copy()
    bad_t[j] = bad_t[j - 1]  # a repeated time stamp after the 30 s close
    with pytest.raises(_core.CoreError, match="time goes backwards"):
        s.push(bad_t, acc, gyr, st, still)
    assert s.get_state() == before
    # The checks nav_stride makes on a trial, on each chunk.
    with pytest.raises(_core.CoreError, match="deg/s"):
        s.push(t, acc, np.rad2deg(gyr), st, still)
    with pytest.raises(_core.CoreError, match="g rather than m/s²"):
        s.push(t, acc / G, gyr, st, still)
    assert s.get_state() == before
    rest = s.push(t, acc, gyr, st, still)
    end = s.finish()
    np.testing.assert_array_equal(np.vstack([first["pos_m"], rest["pos_m"], end["pos_m"]]), straight["pos_m"])


def test_stride_integrator_refuses_deg_s_like_nav_stride(walk45):
    m, args = walk45
    t, acc, gyr, st, still = args
    with pytest.raises(_core.CoreError, match="looks like deg/s"):
        _core.nav_stride(t, acc, np.rad2deg(gyr), st, still)
    with pytest.raises(_core.CoreError, match="looks like deg/s"):
        _core.StrideIntegrator().push(t, acc, np.rad2deg(gyr), st, still)


def test_a_trial_that_starts_in_motion_gets_its_attitude_back_from_the_first_stance():
    # Cut 0.15 s into the first swing (the foot pitched), so the level is found only later.
    m = foot(gait="walk", seed=8, strides=8, turn_every=10, rate_hz=200.0)
    acc, gyr = noisy(m, seed=3)
    k0 = int(np.searchsorted(m.time_s, m.options["rest_s"] + 0.15))
    t, acc, gyr = m.time_s[k0:], acc[k0:], gyr[k0:]
    res = estimate_position(t, acc, gyr, "foot")
    assert res.ok and not res.stance[0]
    # The cut-off stride is reported (its distance before the first stance is not integrated).
    first_stance_s = t[np.argmax(res.stance)] - t[0]
    assert res.qc["unanchored_start_s"] == pytest.approx(first_stance_s) and first_stance_s > 0.1
    assert any("starts mid-stride" in msg for msg in res.qc["messages"]), res.qc["messages"]
    acc3, gyr3 = noisy(m, seed=3)
    whole = estimate_position(m.time_s, acc3, gyr3, "foot")
    assert whole.qc["unanchored_start_s"] <= 0.1 and whole.qc["unanchored_end_s"] <= 0.1, whole.qc
    assert not any("mid-stride" in msg for msg in whole.qc["messages"])

    def up_tilt_deg(q):  # angle of the sensor z axis from vertical
        z = _core.quat_rotate(q, np.tile([0.0, 0.0, 1.0], (len(q), 1)))
        return np.degrees(np.arccos(np.clip(z[:, 2], -1, 1)))

    true_tilt = up_tilt_deg(m.quat[k0:])
    assert true_tilt[0] > 5.0
    # Without re-levelling the attitude before the first stance is the gyro's alone: integrated
    # back from the first stance's level, not forward from a guess at sample 0.
    gyro_only = estimate_position(t, acc, gyr, "foot", relevel=False)
    np.testing.assert_allclose(up_tilt_deg(gyro_only.quat[:30]), true_tilt[:30], atol=1.0)
    np.testing.assert_allclose(up_tilt_deg(res.quat[:30]), true_tilt[:30], atol=1.0)
    for e in m.events[1:]:
        p0 = np.array([np.interp(e["time_s"], t, res.pos_m[:, i]) for i in range(2)])
        p1 = np.array([np.interp(e["end_s"], t, res.pos_m[:, i]) for i in range(2)])
        assert abs(np.linalg.norm(p1 - p0) - e["length_m"]) < 0.03, e


def test_a_trial_without_stance_is_refused_not_integrated():
    t = np.arange(0, 4, 0.005)
    gyr = np.column_stack([np.zeros_like(t), 6 + np.sin(5 * t), np.zeros_like(t)])
    acc = np.column_stack([4 * np.cos(7 * t), np.zeros_like(t), np.full_like(t, G)])
    res = estimate_position(t, acc, gyr, "foot")
    assert res.qc["status"] == "unsupported" and "no stance" in " ".join(res.qc["messages"])
    assert np.isnan(res.pos_m).all()
    with pytest.raises(_core.CoreError, match="no stance"):
        _core.nav_zupt(t, acc, gyr, np.zeros(len(t)), np.zeros(len(t)))
    with pytest.raises(_core.CoreError, match="no stance"):
        _core.nav_stride(t, acc, gyr, np.zeros(len(t)), np.zeros(len(t)))


def test_unknown_placement_falls_back_to_the_flagged_baseline():
    m = foot(gait="walk", seed=0, strides=4, turn_every=10, rate_hz=200.0)
    res = estimate_position(m.time_s, m.acc_m_s2, m.gyr_rad_s, None)
    assert res.method == "double-integration" and res.qc["status"] == "baseline-only"
    assert "diverges" in res.qc["messages"][0]


def test_a_device_that_saturates_on_a_foot_gets_qc_not_numbers():
    m = foot(gait="run", seed=0, strides=4, turn_every=10, rate_hz=200.0)
    acc_r, gyr_r = 1.7 * G, np.deg2rad(150.0)
    acc = np.clip(m.acc_m_s2, -acc_r, acc_r)
    gyr = np.clip(m.gyr_rad_s, -gyr_r, gyr_r)
    res = estimate_position(m.time_s, acc, gyr, "foot", acc_range_m_s2=acc_r, gyr_range_rad_s=gyr_r)
    assert res.qc["status"] == "unsupported" and np.isnan(res.pos_m).all()
    text = " ".join(res.qc["messages"])
    assert "±8 g" in text and "clipped" in text


@pytest.mark.parametrize(
    "bad, match",
    [
        ("deg", "deg/s"),
        ("g", "g rather than m/s²"),
        ("time", "time goes backwards"),
        ("shape", "shape"),
    ],
)
def test_bad_input_is_named(bad, match):
    m = foot(gait="walk", seed=0, strides=3, turn_every=10, rate_hz=200.0)
    t, acc, gyr = m.time_s.copy(), m.acc_m_s2.copy(), m.gyr_rad_s.copy()
    if bad == "deg":
        gyr = np.rad2deg(gyr)
    elif bad == "g":
        acc = acc / G
    elif bad == "time":
        t[10] = t[9]
    else:
        gyr = gyr[:, :2]
    with pytest.raises(_core.CoreError, match=match):
        _core.nav_detect_stance(t, acc, gyr)


def test_unknown_parameters_are_refused():
    with pytest.raises(_core.CoreError, match="unknown ZUPT filter parameter"):
        _core.ZuptFilter(np.array([0, 0, G]), np.zeros(3), zupt_sigma=0.1)


def test_long_walks_are_smoothed_in_bounded_segments_without_losing_accuracy():
    # 60 strides × 1.1 s > 60 s: the smoother closes one segment at a stance and starts another.
    m = foot(gait="walk", seed=7, strides=60, turn_every=15, rate_hz=200.0)
    acc, gyr = noisy(m, seed=7)
    res = estimate_position(m.time_s, acc, gyr, "foot")
    assert m.time_s[-1] > 60.0
    assert ate(res.pos_m, m.pos_m) < 0.08
    # Continuous across the segment boundary: no jump larger than a sample's motion.
    step = np.linalg.norm(np.diff(res.pos_m, axis=0), axis=1)
    assert step.max() < 0.1
