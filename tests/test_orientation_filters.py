"""Orientation filters of issue 3 against closed-form cases and simulated ground truth."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kinetrack import _core

G = 9.80665
FILTERS = {
    "kinetrack": lambda: _core.KinetrackFilter(),
    "mahony": lambda: _core.MahonyFilter(),
    "madgwick": lambda: _core.MadgwickFilter(),
}


def to_wxyz(r: Rotation) -> np.ndarray:
    q = r.as_quat()
    return np.column_stack([q[..., 3], q[..., 0], q[..., 1], q[..., 2]]) if q.ndim == 2 else q[[3, 0, 1, 2]]


def simulate(rate_fn, n, dt, bias=(0, 0, 0), lin_acc_fn=None, r0=None, time_s=None):
    """Ground truth by exact integration of piecewise-constant rates (sample k turns over the
    step ending at k), then gyro = rate + bias, acc = Rᵀ (g ẑ + a_lin)."""
    t = np.arange(n) * dt if time_s is None else np.asarray(time_s)
    w = np.array([rate_fn(tk) for tk in t])
    r = [r0 if r0 is not None else Rotation.identity()]
    for k in range(1, n):
        r.append(r[-1] * Rotation.from_rotvec(w[k] * (t[k] - t[k - 1])))
    rot = Rotation.concatenate(r)
    f_earth = np.tile([0.0, 0.0, G], (n, 1))
    if lin_acc_fn is not None:
        f_earth = f_earth + np.array([lin_acc_fn(tk) for tk in t])
    acc = rot.inv().apply(f_earth)
    return t, w + np.asarray(bias), acc, to_wxyz(rot)


def incl_err_deg(q_est, q_ref):
    return np.degrees(_core.orientation_errors(q_est, q_ref)["inclination_rad"])


# ---- conventions ----


@pytest.mark.parametrize("name", FILTERS)
def test_flat_at_rest_is_identity_and_up_reads_plus_g(name):
    t = np.arange(500) * 0.01
    acc = np.tile([0.0, 0.0, G], (500, 1))
    out = FILTERS[name]().run(t, acc, np.zeros((500, 3)))
    np.testing.assert_allclose(out["quat"][-1], [1, 0, 0, 0], atol=1e-9)
    up = _core.quat_rotate(out["quat"], acc)
    np.testing.assert_allclose(up[-1], [0, 0, G], atol=1e-6)


def test_converters_round_trip_against_scipy():
    q = to_wxyz(Rotation.random(20, random_state=1))
    sl = _core.quat_to_scalar_last(q)
    np.testing.assert_allclose(
        Rotation.from_quat(sl).as_matrix(), Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix(), atol=1e-12
    )
    np.testing.assert_allclose(_core.quat_from_scalar_last(sl), q, atol=1e-15)
    back = _core.quat_ned_to_enu(_core.quat_enu_to_ned(q))
    np.testing.assert_allclose(np.abs(np.sum(back * q, axis=1)), 1.0, atol=1e-12)


def test_orientation_errors_closed_form():
    ref = np.tile([1.0, 0, 0, 0], (2, 1))
    est = to_wxyz(Rotation.from_euler("z", [[10.0], [0.0]], degrees=True))
    est[1] = to_wxyz(Rotation.from_euler("x", 5.0, degrees=True))
    e = _core.orientation_errors(est, ref)
    np.testing.assert_allclose(np.degrees(e["heading_rad"]), [10.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(np.degrees(e["inclination_rad"]), [0.0, 5.0], atol=1e-9)
    np.testing.assert_allclose(np.degrees(e["total_rad"]), [10.0, 5.0], atol=1e-9)
    ref[0] = np.nan
    assert np.isnan(_core.orientation_errors(est, ref)["inclination_rad"][0])


# ---- closed-form motion ----


@pytest.mark.parametrize("name", FILTERS)
def test_static_tilt(name):
    r0 = Rotation.from_euler("xy", [25.0, -40.0], degrees=True)
    t, g, a, q_true = simulate(lambda _: np.zeros(3), 300, 0.01, r0=r0)
    out = FILTERS[name]().run(t, a, g)
    assert incl_err_deg(out["quat"][-1:], q_true[-1:])[0] < 0.05


@pytest.mark.parametrize("name", FILTERS)
def test_constant_rotation_about_vertical(name):
    w = 1.0  # rad/s about earth z (sensor flat, so also sensor z)
    t, g, a, q_true = simulate(lambda _: np.array([0, 0, w]), 1001, 0.01)
    out = FILTERS[name]().run(t, a, g)
    heading = 2 * np.arctan2(out["quat"][-1, 3], out["quat"][-1, 0])
    assert heading == pytest.approx(np.angle(np.exp(1j * w * t[-1])), abs=1e-3)
    assert incl_err_deg(out["quat"], q_true).max() < 0.05


def test_pure_translation_does_not_tilt_the_kinetrack_estimate():
    r0 = Rotation.from_euler("x", 30.0, degrees=True)
    lin = lambda tk: np.array([3.0 * np.sin(2 * np.pi * 0.5 * tk), 2.0 * np.cos(2 * np.pi * 0.3 * tk), 0.0])
    t, g, a, q_true = simulate(lambda _: np.zeros(3), 6000, 0.01, lin_acc_fn=lin, r0=r0)
    # Sanity: the accelerometer alone is far off (the test can fail).
    naive = _core.quat_from_gravity(a)
    assert incl_err_deg(naive, q_true).max() > 10.0
    out = _core.KinetrackFilter().run(t, a, g)
    # It starts from the (contaminated) first accelerometer sample and must converge regardless,
    # to a small fraction of what the accelerometer alone would say.
    err = incl_err_deg(out["quat"], q_true)[3000:]
    assert err.max() < 0.6
    assert err.max() < incl_err_deg(naive, q_true)[3000:].max() / 20


def _wavy_rate(tk):
    return np.array([0.8 * np.sin(1.1 * tk), 0.6 * np.sin(0.7 * tk + 1.0), 0.9 * np.cos(0.5 * tk)])


def test_bias_converges_in_motion():
    bias = np.array([0.01, -0.02, 0.015])
    t, g, a, q_true = simulate(_wavy_rate, 12000, 0.01, bias=bias)
    out = _core.KinetrackFilter().run(t, a, g)
    np.testing.assert_allclose(out["gyr_bias_rad_s"][-1], bias, atol=2e-3)
    assert incl_err_deg(out["quat"], q_true)[6000:].max() < 0.5
    # Without bias estimation, integrating the gyro alone drifts by degrees: the test can fail.
    assert np.degrees(np.linalg.norm(bias)) * t[-1] > 10


def test_bias_at_rest_and_rest_flag():
    bias = np.array([0.005, -0.004, 0.003])
    t, g, a, _ = simulate(lambda _: np.zeros(3), 1000, 0.01, bias=bias)
    out = _core.KinetrackFilter().run(t, a, g)
    assert not out["rest"][:100].any() and out["rest"][-1]
    np.testing.assert_allclose(out["gyr_bias_rad_s"][-1], bias, atol=3e-4)


def test_irregular_time_steps_are_used():
    rng = np.random.default_rng(3)
    time_s = np.cumsum(rng.uniform(0.02, 0.045, 3000))
    t, g, a, q_true = simulate(_wavy_rate, 3000, None, time_s=time_s)
    out = _core.KinetrackFilter().run(t, a, g)
    assert incl_err_deg(out["quat"], q_true).max() < 0.3
    # Integrating with a nominal rate instead is wrong by much more.
    nominal = np.arange(3000) * float(np.mean(np.diff(time_s)))
    wrong = _core.KinetrackFilter(velocity_bound_m_s=100.0).run(nominal, a, g)
    assert incl_err_deg(wrong["quat"], q_true).max() > 1.0


def test_smoother_beats_filter_and_reports_uncertainty():
    bias = np.array([0.01, -0.02, 0.015])
    lin = lambda tk: np.array([2.0 * np.sin(1.3 * tk), 0.0, 1.0 * np.sin(0.9 * tk)])
    t, g, a, q_true = simulate(_wavy_rate, 6000, 0.01, bias=bias, lin_acc_fn=lin)
    f = _core.KinetrackFilter().run(t, a, g)
    s = _core.smooth_orientation(t, a, g)
    ef, es = incl_err_deg(f["quat"], q_true), incl_err_deg(s["quat"], q_true)
    assert np.sqrt(np.mean(es**2)) < 0.8 * np.sqrt(np.mean(ef**2))
    assert np.all(np.isfinite(s["inclination_std_rad"])) and np.all(s["inclination_std_rad"] > 0)
    assert np.all(s["inclination_std_rad"][100:-100] <= f["inclination_std_rad"][100:-100] + 1e-12)
    np.testing.assert_allclose(s["gyr_bias_rad_s"].mean(axis=0), bias, atol=2e-3)


def test_latency_advance_matches_later_truth():
    w = np.array([0.0, 0.0, 3.0])
    t, g, a, q_true = simulate(lambda _: w, 200, 0.01)
    plain = _core.KinetrackFilter().run(t, a, g)["quat"]
    ahead = _core.KinetrackFilter(latency_s=0.01).run(t, a, g)["quat"]
    # Advanced by one step, the output equals the unadvanced output one sample later (up to the
    # Kalman steps' tiny corrections, which the advance cannot know of).
    e = np.degrees(_core.orientation_errors(ahead[1:-1], plain[2:])["total_rad"])
    assert e.max() < 1e-4
    assert np.degrees(_core.orientation_errors(plain[1:-1], plain[2:])["total_rad"]).min() > 1.0


# ---- state ----


@pytest.mark.parametrize("name", FILTERS)
def test_resume_equals_continuous(name):
    t, g, a, _ = simulate(_wavy_rate, 3000, 0.01, bias=(0.01, 0, -0.01))
    whole = FILTERS[name]().run(t, a, g)
    first = FILTERS[name]()
    part1 = first.run(t[:1234], a[:1234], g[:1234])
    state = json.loads(json.dumps(first.get_state()))
    second = FILTERS[name]()
    second.set_state(state)
    part2 = second.run(t[1234:], a[1234:], g[1234:])
    for key in ("quat", "gyr_bias_rad_s", "rest"):
        np.testing.assert_array_equal(np.concatenate([part1[key], part2[key]]), whole[key])


def test_update_equals_run():
    t, g, a, _ = simulate(_wavy_rate, 500, 0.01)
    batch = _core.KinetrackFilter().run(t, a, g)["quat"]
    f = _core.KinetrackFilter()
    qs = [f.update(0.0 if k == 0 else t[k] - t[k - 1], a[k], g[k]) for k in range(len(t))]
    np.testing.assert_array_equal(np.array(qs), batch)


# ---- bad input ----


@pytest.mark.parametrize("name", FILTERS)
def test_bad_input_is_a_clear_error(name):
    t, g, a, _ = simulate(_wavy_rate, 100, 0.01)
    f = FILTERS[name]()
    with pytest.raises(_core.CoreError, match=r"shape \(N, 3\)"):
        f.run(t, a, g[:, :2])
    with pytest.raises(_core.CoreError, match="deg/s"):
        f.run(t, a, np.degrees(g) * 100)
    with pytest.raises(_core.CoreError, match="not finite"):
        bad = g.copy()
        bad[5, 1] = np.nan
        f.run(t, a, bad)
    with pytest.raises(_core.CoreError, match="backwards"):
        f.run(t[::-1], a, g)
    with pytest.raises(_core.CoreError, match="looks like g"):
        f.run(t, a / G, g)
    with pytest.raises(_core.CoreError, match="samples"):
        f.run(t[:-1], a, g)


def test_bad_parameters_and_state():
    with pytest.raises(_core.CoreError, match="unknown KinetrackFilter parameter"):
        _core.KinetrackFilter(gain=1.0)
    with pytest.raises(_core.CoreError, match="must be > 0"):
        _core.KinetrackFilter(velocity_bound_m_s=-1.0)
    f = _core.KinetrackFilter()
    with pytest.raises(_core.CoreError):
        f.set_state({"quat": [1, 0, 0]})
    t, g, a, _ = simulate(_wavy_rate, 100, 0.01)
    f.run(t, a, g)
    with pytest.raises(_core.CoreError, match="not after the last sample"):
        f.run(t, a, g)
