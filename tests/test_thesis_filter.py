"""The thesis attitude filter (Rust core, both variants) against independent truth: the
pure-Python port of process_data.m, closed-form cases, resume = continuous, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.bench.matlab_port import qmult, qvrot, run_port
from kinetrack.estimate.thesis import ThesisResult, run_thesis_filter

G = 9.80665
KEYS = ("quat", "gyr_bias_rad_s", "rest", "vel_m_s", "pos_m", "acc_earth_free_m_s2")


def ticks(n: int, seed: int = 0) -> np.ndarray:
    """Irregular ≈30 Hz sample times on the device's 512 Hz tick grid."""
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.integers(12, 23, n)) / 512.0


def recording(n: int = 4000, seed: int = 1, g0: float = 9.81):
    """Rest (with bias and noise), rotation, shaking, tilted rest: every branch of the filter."""
    rng = np.random.default_rng(seed)
    t = ticks(n, seed)
    gyr = rng.normal(0.0, 0.003, (n, 3)) + [0.01, -0.02, 0.005]
    acc = np.tile([0.0, 0.0, g0], (n, 1)) + rng.normal(0.0, 0.02, (n, 3))
    gyr[1500:2200] += [0.3, 0.5, -0.4]
    acc[1500:2200] += rng.normal(0.0, 1.0, acc[1500:2200].shape)
    gyr[2600:3000] += [-0.6, 0.2, 0.1]
    tilt = np.array([0.0, g0 * math.sin(0.3), g0 * math.cos(0.3)])
    acc[3000:] = tilt + rng.normal(0.0, 0.01, acc[3000:].shape)
    return t, gyr, acc


def rot_z(q: np.ndarray) -> float:
    """Rotation angle about z of a [w,x,y,z] quaternion that is a pure yaw."""
    return 2.0 * math.atan2(q[3], q[0])


def rotate(q, v):
    """Sensor→earth rotation with the port's (independent) scalar-last helpers."""
    return np.array(qvrot([q[1], q[2], q[3], q[0]], list(v)))


# --- the MATLAB port oracle -------------------------------------------------------------------


@pytest.mark.parametrize("startup", [1000, 200, 0])
def test_published_variant_matches_the_matlab_port(startup):
    t, gyr, acc = recording()
    port = run_port(t, acc, gyr, calibration_packets=startup)
    rust = _core.ThesisFilter("published", startup_samples=startup).run(t, acc, gyr)
    assert np.array_equal(port.rest, rust["rest"])
    assert port.rest.mean() > 0.2 and (~port.rest).mean() > 0.2, "both branches must run"
    for key in KEYS:
        if key == "rest":
            continue
        ref = getattr(port, key)
        scale = max(1.0, float(np.abs(ref).max()))
        np.testing.assert_allclose(rust[key], ref, rtol=0, atol=1e-9 * scale, err_msg=key)


def test_port_helpers_are_hamilton_scalar_last():
    # i ⊗ j = k in scalar-last layout, and a quarter turn about z maps x to y.
    assert qmult([1, 0, 0, 0], [0, 1, 0, 0]) == [0, 0, 1, 0]
    s = math.sqrt(0.5)
    np.testing.assert_allclose(qvrot([0, 0, s, s], [1, 0, 0]), [0, 1, 0], atol=1e-15)


def test_published_velocity_line_keeps_its_operator_precedence():
    # Flat and never at rest (a rest window that excludes 1 g): each sample adds the rotated g_lpf (in g,
    # −1 on z) without Δt, plus 9.81·Δt — `vel + R g_lpf − [0 0 −1]*Δt*9.81` as printed.
    n = 300
    t = ticks(n)
    f = _core.ThesisFilter(
        "published", startup_samples=0, rest_norm_min=1.5, rest_norm_max=2.0, initial_quat=[1.0, 0.0, 0.0, 0.0]
    )
    out = f.run(t, np.tile([0.0, 0.0, 9.81], (n, 1)), np.zeros((n, 3)))
    assert not out["rest"].any()
    # lpf starts at zero (accumulators of capture.m), so g_lpf_z = −(1 − 0.7^(i+1)).
    i = np.arange(n)
    g_lpf_z = -(1.0 - 0.7 ** (i + 1))
    dt = np.diff(t, prepend=t[0])
    expect = np.cumsum(g_lpf_z + 9.81 * dt)
    np.testing.assert_allclose(out["vel_m_s"][:, 2], expect, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out["pos_m"][:, 2], np.cumsum(expect * dt), rtol=1e-12, atol=1e-9)


# --- closed-form cases ------------------------------------------------------------------------


@pytest.mark.parametrize("variant", ["published", "fixed"])
def test_flat_at_rest_stays_identity_with_no_bias_growth(variant):
    n = 3000
    out = _core.ThesisFilter(variant).run(ticks(n), np.tile([0.0, 0.0, G], (n, 1)), np.zeros((n, 3)))
    np.testing.assert_allclose(out["quat"], np.tile([1.0, 0, 0, 0], (n, 1)), atol=1e-12)
    assert np.all(out["gyr_bias_rad_s"] == 0.0)
    assert out["rest"][-1000:].all()
    if variant == "fixed":
        assert np.all(out["vel_m_s"][-1000:] == 0.0) and np.all(out["pos_m"][-1000:] == 0.0)
    else:
        # Printed: the velocity gained in the 31 samples before rest is frozen, not zeroed, and
        # the position keeps integrating it at rest.
        assert np.all(out["vel_m_s"][-1] == out["vel_m_s"][-1000]) and out["vel_m_s"][-1, 2] < -10
        assert abs(out["pos_m"][-1, 2]) > abs(out["pos_m"][-1000, 2]) + 100


def test_fixed_recovers_a_static_tilt_exactly():
    n = 300
    tilt_rad = 0.7
    axis = np.array([0.6, -0.8, 0.0])
    q_true = np.r_[math.cos(tilt_rad / 2), math.sin(tilt_rad / 2) * axis]
    acc = rotate(q_true * [1, -1, -1, -1], [0.0, 0.0, G])  # earth up seen in the sensor frame
    out = _core.ThesisFilter("fixed").run(ticks(n), np.tile(acc, (n, 1)), np.zeros((n, 3)))
    q = out["quat"][-1]
    np.testing.assert_allclose(rotate(q, acc), [0.0, 0.0, G], atol=1e-9)
    np.testing.assert_allclose(np.abs(q), np.abs(q_true), atol=1e-9)
    np.testing.assert_allclose(out["acc_earth_free_m_s2"][-1], 0.0, atol=1e-9)


def test_published_gets_the_inclination_but_mirrors_the_tilt():
    # The printed correction compares q(−k)q* (earth frame) with the sensor-frame g, so after the
    # snap the inclination angle is right but the tilt is the inverse one: q ≈ conj(q_true).
    n = 1300
    tilt_rad = 0.5
    q_true = np.array([math.cos(tilt_rad / 2), math.sin(tilt_rad / 2), 0.0, 0.0])
    acc = rotate(q_true * [1, -1, -1, -1], [0.0, 0.0, 9.81])
    out = _core.ThesisFilter("published").run(ticks(n), np.tile(acc, (n, 1)), np.zeros((n, 3)))
    q = out["quat"][-1]
    up_z = rotate(q, [0.0, 0.0, 1.0])[2]
    assert math.acos(up_z) == pytest.approx(tilt_rad, abs=1e-9)
    np.testing.assert_allclose(q, q_true * [1, -1, -1, -1], atol=1e-9)


@pytest.mark.parametrize("variant", ["published", "fixed"])
def test_constant_rate_about_z_integrates_to_omega_t(variant):
    n = 900
    omega = 0.8
    t = ticks(n)
    gyr = np.tile([0.0, 0.0, omega], (n, 1))
    acc = np.tile([0.0, 0.0, G], (n, 1))
    # Published: bias frozen (k_bias = 1), else its IIR learns the rotation (tested below).
    params = {"k_bias": 1.0, "startup_samples": 0} if variant == "published" else {}
    out = _core.ThesisFilter(variant, **params).run(t, acc, gyr)
    # Each Euler step of angle ωΔt turns by exactly 2·atan(ωΔt/2) after normalising; ≈ ωt.
    steps = 2.0 * np.arctan(0.5 * omega * np.diff(t))
    expect = np.concatenate([[0.0], np.cumsum(steps)])
    got = np.unwrap([rot_z(q) for q in out["quat"]])
    np.testing.assert_allclose(got, expect, atol=1e-9)
    assert got[-1] == pytest.approx(omega * (t[-1] - t[0]), rel=1e-4)


def test_fixed_learns_a_constant_bias_at_rest():
    rng = np.random.default_rng(3)
    n = 3000
    bias = np.array([0.02, -0.012, 0.03])
    gyr = bias + rng.normal(0.0, 0.002, (n, 3))
    acc = np.tile([0.0, 0.0, G], (n, 1)) + rng.normal(0.0, 0.01, (n, 3))
    out = _core.ThesisFilter("fixed").run(ticks(n), acc, gyr)
    np.testing.assert_allclose(out["gyr_bias_rad_s"][-1], bias, atol=5e-4)
    assert np.all(out["gyr_bias_rad_s"][0] == 0.0)
    tilt = np.degrees(np.arccos(np.clip([rotate(q, [0, 0, 1])[2] for q in out["quat"]], -1, 1)))
    first_rest = int(np.argmax(out["rest"]))
    assert 0 < first_rest < 40  # τ_rest = 30 samples at 30 Hz, i.e. 1 s
    # Before the first rest the unknown bias tilts the estimate; from then on it stays level.
    assert tilt[first_rest:].max() < 0.2


def test_published_learns_the_start_up_bias():
    rng = np.random.default_rng(4)
    n = 2000
    bias = np.array([-0.015, 0.01, 0.025])
    gyr = bias + rng.normal(0.0, 0.002, (n, 3))
    out = _core.ThesisFilter("published").run(ticks(n), np.tile([0.0, 0.0, 9.81], (n, 1)), gyr)
    np.testing.assert_allclose(out["gyr_bias_rad_s"][999], gyr[:1000].mean(axis=0), atol=1e-15)
    np.testing.assert_allclose(out["gyr_bias_rad_s"][-1], bias, atol=5e-4)


def test_published_learns_rotation_as_bias_fixed_does_not():
    n = 12000  # ≈ 6.5 min at 30 Hz: 12 bias time constants of 0.9995 per sample
    omega = 0.3
    gyr = np.tile([0.0, 0.0, omega], (n, 1))
    acc = np.tile([0.0, 0.0, G], (n, 1))
    pub = _core.ThesisFilter("published", startup_samples=0).run(ticks(n), acc, gyr)
    fix = _core.ThesisFilter("fixed").run(ticks(n), acc, gyr)
    # Published: b_n = ω(1 − k^n) — the rotation is absorbed into the bias.
    k_n = 0.9995 ** np.arange(1, n + 1)
    np.testing.assert_allclose(pub["gyr_bias_rad_s"][:, 2], omega * (1.0 - k_n), rtol=1e-9)
    assert pub["gyr_bias_rad_s"][-1, 2] > 0.99 * omega
    assert np.all(fix["gyr_bias_rad_s"] == 0.0)
    assert not fix["rest"].any()


def test_fixed_displacement_of_constant_acceleration_is_half_a_t_squared():
    n = 200
    t = ticks(n)
    a = np.array([3.0, -1.0, 0.0])  # |f| = 1.05 g: not rest
    acc = np.tile(a + [0.0, 0.0, G], (n, 1))
    out = run_thesis_filter(t, acc, np.zeros((n, 3)), initial_quat=[1.0, 0.0, 0.0, 0.0])
    assert not out.rest.any()
    tau = t - t[0]
    np.testing.assert_allclose(out.vel_m_s, np.outer(tau, a), atol=1e-9)
    np.testing.assert_allclose(out.pos_m, 0.5 * np.outer(tau**2, a), atol=1e-9)
    np.testing.assert_allclose(out.acc_earth_free_m_s2, np.tile(a, (n, 1)), atol=1e-12)


def test_fixed_zeroes_velocity_at_rest():
    n = 400
    t = ticks(n)
    acc = np.tile([0.0, 0.0, G], (n, 1))
    acc[:60] += [3.0, 0.0, 0.0]
    acc[60:120] -= [3.0, 0.0, 0.0]
    out = run_thesis_filter(t, acc, np.zeros((n, 3)), initial_quat=[1.0, 0.0, 0.0, 0.0])
    rest = out.rest
    assert rest[-200:].all() and not rest[:120].any()
    assert np.all(out.vel_m_s[rest] == 0.0)
    assert np.all(out.pos_m[-1] == out.pos_m[np.argmax(rest)])
    assert out.pos_m[-1, 0] > 1.0


def test_fixed_rest_survives_a_scale_error_and_a_high_rate():
    rng = np.random.default_rng(5)
    # 1.5 % accelerometer scale error at 30 Hz: above the printed 1.01 g bound.
    n = 600
    acc = np.tile([0.0, 0.0, 1.015 * 9.81], (n, 1)) + rng.normal(0.0, 0.005, (n, 3))
    gyr = np.zeros((n, 3))
    assert not _core.ThesisFilter("published", startup_samples=100).run(ticks(n), acc, gyr)["rest"].any()
    assert _core.ThesisFilter("fixed").run(ticks(n), acc, gyr)["rest"][60:].all()
    # 286 Hz (BROAD's rate) with noise whose sample-to-sample change exceeds 0.01 g.
    n = 3000
    t = np.arange(n) / 285.7
    acc = np.tile([0.0, 0.0, 9.81], (n, 1)) + rng.normal(0.0, 0.06, (n, 3))
    gyr = rng.normal(0.0, 0.005, (n, 3))
    assert np.median(np.linalg.norm(np.diff(acc, axis=0), axis=1)) / 9.81 > 0.01
    assert not _core.ThesisFilter("published", startup_samples=100).run(t, acc, gyr)["rest"].any()
    fixed = _core.ThesisFilter("fixed").run(t, acc, gyr)["rest"]
    assert fixed[400:].all()  # 1 s hold (30 samples at the 30 Hz reference) = 286 samples


# --- state: resume = continuous ---------------------------------------------------------------


@pytest.mark.parametrize("variant,params", [("published", {}), ("fixed", {}), ("fixed", {"startup_samples": 300})])
def test_chunked_runs_after_json_state_restore_equal_one_run(variant, params):
    t, gyr, acc = recording()
    whole = _core.ThesisFilter(variant, **params).run(t, acc, gyr)
    parts = {k: [] for k in KEYS}
    state = None
    for lo, hi in [(0, 1), (1, 299), (299, 1000), (1000, 1001), (1001, 2718), (2718, len(t))]:
        f = _core.ThesisFilter(variant, **params)
        if state is not None:
            f.set_state(json.loads(json.dumps(state)))
        out = f.run(t[lo:hi], acc[lo:hi], gyr[lo:hi])
        for k in KEYS:
            parts[k].append(out[k])
        state = f.get_state()
    for k in KEYS:
        assert np.array_equal(np.concatenate(parts[k]), whole[k]), k


def test_streaming_updates_equal_the_batch():
    t, gyr, acc = recording(1600)
    whole = _core.ThesisFilter("fixed").run(t, acc, gyr)
    f = _core.ThesisFilter("fixed")
    for i in range(len(t)):
        o = f.update(float(t[i]), acc[i], gyr[i])
        assert np.array_equal(o["quat"], whole["quat"][i])
        assert o["rest"] == whole["rest"][i]
        assert np.array_equal(o["pos_m"], whole["pos_m"][i])


def test_params_and_wrapper():
    f = _core.ThesisFilter("published", k_bias=0.999)
    p = f.params()
    assert p["variant"] == "published" and p["k_bias"] == 0.999 and p["startup_samples"] == 1000
    assert _core.ThesisFilter().params()["variant"] == "fixed"
    t, gyr, acc = recording(500)
    res = run_thesis_filter(t, acc, gyr, variant="published", startup_samples=10)
    assert isinstance(res, ThesisResult)
    direct = _core.ThesisFilter("published", startup_samples=10).run(t, acc, gyr)
    assert all(np.array_equal(getattr(res, k), direct[k]) for k in KEYS)
    assert res.rest.dtype == bool and res.quat.shape == (500, 4)


# --- bad input --------------------------------------------------------------------------------


def test_bad_input_errors_name_the_problem():
    t, gyr, acc = recording(200)
    f = _core.ThesisFilter()
    with pytest.raises(_core.CoreError, match="samples"):
        f.run(t[:-1], acc, gyr)
    with pytest.raises(_core.CoreError, match=r"shape \(N, 3\)"):
        f.run(t, acc, gyr[:, :2])
    with pytest.raises(_core.CoreError, match="deg/s"):
        f.run(t, acc, np.degrees(gyr) + [0, 0, 100.0])
    with pytest.raises(_core.CoreError, match="units of g"):
        f.run(t, acc / 9.81, gyr)
    bad = acc.copy()
    bad[7, 1] = np.nan
    with pytest.raises(_core.CoreError, match="not finite"):
        f.run(t, bad, gyr)
    back = t.copy()
    back[50] = back[49]
    with pytest.raises(_core.CoreError, match="time"):
        f.run(back, acc, gyr)
    f.run(t, acc, gyr)
    with pytest.raises(_core.CoreError, match="time must increase"):
        f.run(t, acc, gyr)
    with pytest.raises(_core.CoreError, match="unknown ThesisFilter parameter"):
        _core.ThesisFilter(k_bais=0.9)
    with pytest.raises(_core.CoreError, match="variant"):
        _core.ThesisFilter("matlab")
    with pytest.raises(_core.CoreError, match="k_accel"):
        _core.ThesisFilter(k_accel=1.0)
    with pytest.raises(_core.CoreError, match="unit quaternion"):
        _core.ThesisFilter(initial_quat=[2.0, 0, 0, 0])
    state = f.get_state()
    state["quat"] = [float("nan")] * 4
    with pytest.raises(_core.CoreError):
        f.set_state(state)
    with pytest.raises(_core.CoreError, match="does not fit"):
        f.set_state({"quat": [1, 0, 0, 0]})


# --- bench records ----------------------------------------------------------------------------


def test_bench_records_are_flat_and_complete():
    from kinetrack.bench.filter import measure

    records = measure(3000, chunk=256, port_samples=500, repeats=1)
    methods = {r["method"] for r in records}
    assert {"thesis-published-rust-batch", "thesis-fixed-rust-batch", "thesis-published-python-port"} <= methods
    for r in records:
        assert r["dataset"] == "synthetic" and r["metric"] == "throughput_samples_per_s"
        assert r["unit"] == "samples/s" and r["value"] > 0


# --- real data --------------------------------------------------------------------------------


def inclination_errors_deg(q_est: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """BROAD's inclination error 2·acos(sqrt(e_w² + e_z²)), e = q_est ⊗ q_ref*."""
    w1, x1, y1, z1 = q_est.T
    w2, x2, y2, z2 = (q_ref * [1, -1, -1, -1]).T
    ew = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    ez = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
    return np.degrees(2.0 * np.arccos(np.clip(np.sqrt(ew**2 + ez**2), 0.0, 1.0)))


def broad_trial(path):
    h5py = pytest.importorskip("h5py")
    with h5py.File(path, "r") as fh:
        rate = float(fh.attrs["sampling_rate"])
        gyr = fh["imu_gyr"][:]
        acc = fh["imu_acc"][:]
        ref = fh["opt_quat"][:]
        movement = fh["movement"][:].astype(bool).ravel()
    return np.arange(len(gyr)) / rate, gyr, acc, ref, movement


@pytest.mark.slow
def test_broad_inclination_fixed_beats_published(data_root):
    files = sorted((data_root / "broad").glob("*.hdf5"))
    if not files:
        pytest.skip("no BROAD trials")
    rmse = {"published": [], "fixed": []}
    for path in files:
        t, gyr, acc, ref, movement = broad_trial(path)
        ok = movement & np.all(np.isfinite(ref), axis=1)
        for variant in rmse:
            q = _core.ThesisFilter(variant).run(t, acc, gyr)["quat"]
            err = inclination_errors_deg(q, ref)[ok]
            rmse[variant].append(float(np.sqrt(np.mean(err**2))))
    pub, fix = np.mean(rmse["published"]), np.mean(rmse["fixed"])
    print(f"BROAD inclination RMSE, mean over {len(files)} trials: published {pub:.1f}°, fixed {fix:.1f}°")
    assert fix < 10.0
    assert fix < pub / 3.0
