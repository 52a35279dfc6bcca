"""The kinetrack filter's physical models (lever arm, gyro saturation), the thesis-device
reduction, the estimate API and the orientation benchmark on synthetic BROAD-format files."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kinetrack import _core
from kinetrack.errors import KinetrackError
from kinetrack.estimate.orientation import estimate_orientation
from kinetrack.sim import thesis_device

G = 9.80665


def to_wxyz(r: Rotation) -> np.ndarray:
    q = r.as_quat()
    return np.column_stack([q[:, 3], q[:, 0], q[:, 1], q[:, 2]])


def pivot_motion(lever_m, n=20000, dt=0.005, seed=0):
    """Sensor turning about a fixed pivot at `lever_m` (sensor frame) from it: position
    p = R r, specific force = Rᵀ (p̈ + g ẑ) by central differences of the exact positions."""
    t = np.arange(n) * dt
    rate = np.column_stack([2.0 * np.sin(1.7 * t), 1.5 * np.sin(2.3 * t + 0.5), 1.0 * np.cos(1.1 * t)])
    r = [Rotation.identity()]
    for k in range(1, n):
        r.append(r[-1] * Rotation.from_rotvec(rate[k] * dt))
    rot = Rotation.concatenate(r)
    p = rot.apply(np.asarray(lever_m))
    acc_e = np.zeros_like(p)
    acc_e[1:-1] = (p[2:] - 2 * p[1:-1] + p[:-2]) / dt**2
    acc_e[0], acc_e[-1] = acc_e[1], acc_e[-2]
    acc = rot.inv().apply(acc_e + [0.0, 0.0, G])
    return t, rate, acc, to_wxyz(rot)


def incl_deg(q, q_true):
    return np.degrees(_core.orientation_errors(q, q_true)["inclination_rad"])


def test_lever_arm_is_estimated_and_explains_turning_about_a_pivot():
    lever = np.array([0.15, -0.05, 0.08])
    t, g, a, q_true = pivot_motion(lever)
    with_arm = _core.KinetrackFilter(lever_arm_init_m=0.2)
    out = with_arm.run(t, a, g)
    np.testing.assert_allclose(with_arm.get_state()["lever_arm_m"], lever, atol=0.02)
    without = _core.KinetrackFilter(lever_arm_init_m=0.0).run(t, a, g)
    e_with = np.sqrt(np.mean(incl_deg(out["quat"], q_true)[5000:] ** 2))
    e_without = np.sqrt(np.mean(incl_deg(without["quat"], q_true)[5000:] ** 2))
    assert e_with < 0.5 * e_without


def test_clipped_gyro_is_distrusted_and_tilt_recovers():
    dt, n = 0.01, 4000
    t = np.arange(n) * dt
    rate = np.zeros((n, 3))
    rate[500:600, 0] = np.deg2rad(400.0)  # one second at 400 °/s: 400° about x
    r = [Rotation.identity()]
    for k in range(1, n):
        r.append(r[-1] * Rotation.from_rotvec(rate[k] * dt))
    rot = Rotation.concatenate(r)
    acc = rot.inv().apply(np.tile([0.0, 0.0, G], (n, 1)))
    rng_rad_s = np.deg2rad(150.0)
    clipped = np.clip(rate, -rng_rad_s, rng_rad_s)
    q_true = to_wxyz(rot)
    told = _core.KinetrackFilter(gyr_range_rad_s=rng_rad_s * 0.999).run(t, acc, clipped)
    blind = _core.KinetrackFilter().run(t, acc, clipped)
    # Right after the burst both are far off (250° of rotation were never measured) ...
    assert incl_deg(blind["quat"][610:611], q_true[610:611])[0] > 20
    # ... but knowing the range, the filter re-levels within seconds of rest.
    e_told = incl_deg(told["quat"], q_true)
    e_blind = incl_deg(blind["quat"], q_true)
    assert e_told[1100] < 1.0
    assert e_told[700] < e_blind[700]


def test_thesis_device_reduction():
    n = 30000
    t = np.arange(n) / 285.7
    gyr = np.column_stack([np.deg2rad(300.0) * np.sin(t), np.zeros(n), np.zeros(n)])
    acc = np.column_stack([30.0 * np.sin(t), np.zeros(n), np.full(n, G)])
    tr, ar, gr, idx = thesis_device.reduce(t, acc, gyr)
    dts = np.diff(tr)
    assert 28.0 < 1.0 / dts.mean() < 32.0
    assert dts.std() > 0.003  # irregular
    np.testing.assert_allclose(np.round(dts * 512), dts * 512, atol=1e-6)  # 512 Hz tick grid
    assert np.abs(gr).max() <= np.deg2rad(150.0) + 1e-12 and np.abs(gr).max() > np.deg2rad(149)
    assert np.abs(ar).max() <= 1.7 * G + 1e-12
    assert np.all(np.abs(t[idx] - tr) <= 0.5 / 285.7 + 1e-12)


def test_estimate_api_dispatches_and_rejects_unknown_methods():
    t = np.arange(300) * 0.01
    g = np.zeros((300, 3))
    a = np.tile([0.0, 0.0, G], (300, 1))
    for m in ("kinetrack", "smoother", "mahony", "madgwick"):
        out = estimate_orientation(t, a, g, method=m)
        np.testing.assert_allclose(out["quat"][-1], [1, 0, 0, 0], atol=1e-9)
    with pytest.raises(KinetrackError, match="unknown orientation method"):
        estimate_orientation(t, a, g, method="kalman9000")


def _write_trial(path, seed):
    h5py = pytest.importorskip("h5py")
    fs = 100.0
    rng = np.random.default_rng(seed)
    n = 3000
    t = np.arange(n) / fs
    rate = np.column_stack([0.5 * np.sin(0.9 * t + seed), 0.4 * np.sin(1.3 * t), 0.3 * np.cos(0.7 * t)])
    rate[:300] = 0.0
    r = [Rotation.identity()]
    for k in range(1, n):
        r.append(r[-1] * Rotation.from_rotvec(rate[k] / fs))
    rot = Rotation.concatenate(r)
    acc = rot.inv().apply(np.tile([0.0, 0.0, G], (n, 1))) + rng.normal(0, 0.02, (n, 3))
    q = to_wxyz(rot)
    q[1000:1010] = np.nan  # markers lost
    with h5py.File(path, "w") as h:
        h["imu_gyr"] = rate + rng.normal(0, 0.002, (n, 3))
        h["imu_acc"] = acc
        h["opt_quat"] = q
        h["movement"] = np.arange(n) >= 300
        h.attrs["sampling_rate"] = fs


def test_orientation_benchmark_on_synthetic_trials(tmp_path, monkeypatch, capsys):
    from kinetrack.bench import orientation as bench

    for i, name in enumerate(["01_a", "02_b"]):
        _write_trial(tmp_path / f"{name}.hdf5", i)
    (tmp_path / "trials.json").write_text(
        json.dumps({"trials": {"01_a": {"groups": ["all_trials", "slow"]}, "02_b": {"groups": ["all_trials", "fast"]}}})
    )
    monkeypatch.setitem(sys.modules, "imufusion", None)  # a peer missing from the environment
    p = argparse.ArgumentParser()
    bench.add_arguments(p)
    out = tmp_path / "records.json"
    args = p.parse_args(
        [
            "--data",
            str(tmp_path),
            "--out",
            str(out),
            "--methods",
            "kinetrack,kinetrack_smoother,kinetrack_mahony,imufusion",
            "--throughput-samples",
            "2000",
        ]
    )
    assert bench.run(args) == 0
    records = json.loads(out.read_text())
    assert all({"dataset", "trial", "method", "metric", "value", "unit"} <= set(r) for r in records)
    incl = {(r["trial"], r["method"]): r["value"] for r in records if r["metric"] == "inclination_rmse_deg"}
    assert set(incl) == {
        (t, m) for t in ("01_a", "02_b") for m in ("kinetrack", "kinetrack_smoother", "kinetrack_mahony")
    }
    assert all(np.isfinite(v) and v < 1.0 for v in incl.values())
    assert {r["method"] for r in records if r["metric"] == "heading_rmse_deg"} >= {"kinetrack"}
    assert any(r["method"] == "imufusion" and r["metric"] == "missing" for r in records)
    assert {r["method"] for r in records if r["metric"] == "throughput_samples_per_s"} == {
        "kinetrack",
        "kinetrack_smoother",
        "kinetrack_mahony",
    }
    printed = capsys.readouterr().out
    assert "MISSING" in printed and "all_trials" in printed and "fast" in printed
