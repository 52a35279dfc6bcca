"""Calibration procedures against synthetic devices with known true parameters.

Counts are generated here with numpy from a "true" profile (the model inverted in
`test_profile.inverse_counts`); the procedures see only the counts through the nominal
thesis profile and must recover the truth.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.calibrate import (
    CalibrationWarning,
    find_static_poses,
    fit_six_position,
    load_profile,
    six_position_calibration,
    startup_calibration,
    temperature_calibration,
)
from kinetrack.errors import KinetrackError
from test_profile import inverse_counts

G0 = 9.80665
RATE_HZ = 30.0
TRUE_ACC = {
    "offset_g": [0.03, -0.09, 0.02],
    "scale": [2.15, 2.08, 2.11],
    "misalignment": [[1.0, 0.012, -0.018], [0.0, 1.0, 0.025], [0.0, 0.0, 1.0]],
}
TRUE_GYR = {"bias_counts": [4120.0, 4071.0, 4101.0], "temp_bias_counts_per_c": [2.0, -1.5, 0.8]}


def nominal():
    return load_profile("thesis-nelson2005")


def true_device():
    return nominal().with_updates(acc=TRUE_ACC, gyr=TRUE_GYR, name="true-device")


def to_counts(profile, acc, gyr, temp, rng):
    """Quantised counts of a device described by `profile` seeing `acc`, `gyr` at `temp`."""
    tch = profile.channels["temp"]
    counts = inverse_counts(profile, acc, gyr, temp)
    t_counts = np.round(counts[:, tch])
    temp_q = (t_counts - 4096.0) / 13.76 + 25.0  # what the device's temperature channels say
    counts = inverse_counts(profile, acc, gyr, temp_q)
    return np.clip(np.round(counts), 0, 8191).astype(np.uint16)


def pose_directions():
    dirs = [[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0], [0, 0, 1]]
    s = 1 / np.sqrt(3)
    dirs += [[x, y, z] for x in (s, -s) for y in (s, -s) for z in (s, -s)]
    dirs += [[0, 0, -1]]
    return np.array(dirs, dtype=float)


def six_position_recording(rng, dirs, hold_s=4.0, move_s=2.0, noise_m_s2=0.02, noise_rad_s=0.004):
    """Hold each 'up' direction (specific force = g0·dir), turning between them."""
    acc, gyr = [], []
    n_hold, n_move = int(hold_s * RATE_HZ), int(move_s * RATE_HZ)
    for k, u in enumerate(dirs):
        acc.append(np.repeat(u[None] * G0, n_hold, axis=0))
        gyr.append(np.zeros((n_hold, 3)))
        if k + 1 < len(dirs):
            v = dirs[k + 1]
            axis = np.cross(u, v)
            if np.linalg.norm(axis) < 1e-9:
                axis = np.cross(u, [0.3, 0.5, 0.8])
            axis /= np.linalg.norm(axis)
            angle = np.arccos(np.clip(u @ v, -1, 1))
            f = (np.arange(n_move) + 0.5) / n_move
            th = angle * (3 * f**2 - 2 * f**3)  # smooth start and stop
            # Rodrigues: u rotated about axis by th (axis ⟂ u).
            w = np.cross(axis, u)
            acc.append(G0 * (np.cos(th)[:, None] * u + np.sin(th)[:, None] * w))
            gyr.append(np.outer(angle * 6 * (f - f**2) / move_s, axis))
    acc, gyr = np.vstack(acc), np.vstack(gyr)
    acc = acc + rng.normal(0, noise_m_s2, acc.shape)
    gyr = gyr + rng.normal(0, noise_rad_s, gyr.shape)
    time_s = np.arange(len(acc)) / RATE_HZ + rng.uniform(0, 0.004, len(acc))
    return time_s, acc, gyr


def test_six_position_recovers_offset_scale_and_misalignment_from_a_continuous_recording():
    rng = np.random.default_rng(7)
    dirs = pose_directions()
    time_s, acc_true, gyr_true = six_position_recording(rng, dirs)
    counts = to_counts(true_device(), acc_true, gyr_true, np.full((len(time_s), 3), 25.0), rng)
    cal = nominal().apply(counts)

    poses = find_static_poses(time_s, cal.acc_m_s2, cal.gyr_rad_s)
    assert len(poses) == len(dirs)
    new = six_position_calibration(
        nominal(), time_s=time_s, acc_m_s2=cal.acc_m_s2, gyr_rad_s=cal.gyr_rad_s, name="fitted"
    )
    acc = new["acc"]
    np.testing.assert_allclose(acc["offset_g"], TRUE_ACC["offset_g"], atol=2e-3)
    np.testing.assert_allclose(acc["scale"], TRUE_ACC["scale"], rtol=2e-3)
    np.testing.assert_allclose(acc["misalignment"], TRUE_ACC["misalignment"], atol=2e-3)
    report = new.history[-1]
    assert report["procedure"] == "six-position" and report["model"] == "full"
    assert report["n_poses"] == len(dirs) and report["condition"] < 20
    assert report["residual_rms_m_s2"] < 0.01 < report["initial_rms_m_s2"]
    # The new profile reads the true specific force in every pose.
    fixed = new.apply(counts)
    for a, b, u in zip(poses.start, poses.stop, dirs):
        np.testing.assert_allclose(fixed.acc_m_s2[a:b].mean(axis=0), u * G0, atol=0.02)


def test_six_poses_fit_offset_and_scale():
    rng = np.random.default_rng(3)
    dirs = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    truth = nominal().with_updates(acc={"offset_g": [0.03, -0.09, 0.02], "scale": [2.15, 2.08, 2.11]})
    counts = to_counts(
        truth,
        np.repeat(dirs * G0, 200, axis=0) + rng.normal(0, 0.02, (1200, 3)),
        np.zeros((1200, 3)),
        np.full((1200, 3), 25.0),
        rng,
    )
    means = nominal().apply(counts).acc_m_s2.reshape(6, 200, 3).mean(axis=1)
    fit = fit_six_position(means)
    assert fit.model == "diagonal" and fit.n_poses == 6
    new = six_position_calibration(nominal(), means)
    np.testing.assert_allclose(new["acc"]["offset_g"], [0.03, -0.09, 0.02], atol=2e-3)
    np.testing.assert_allclose(new["acc"]["scale"], [2.15, 2.08, 2.11], rtol=2e-3)
    np.testing.assert_allclose(new["acc"]["misalignment"], np.eye(3), atol=1e-12)


def test_degenerate_poses_are_refused_with_a_clear_error():
    tilt = np.deg2rad(20)
    phi = np.arange(8) * np.pi / 4
    near_up = G0 * np.column_stack([np.sin(tilt) * np.cos(phi), np.sin(tilt) * np.sin(phi), np.full(8, np.cos(tilt))])
    with pytest.raises(_core.CoreError, match="degenerate"):
        fit_six_position(near_up)
    with pytest.raises(_core.CoreError, match="at least 6"):
        fit_six_position(near_up[:5])
    with pytest.raises(_core.CoreError, match="m/s²"):
        fit_six_position(pose_directions())  # in g, not m/s²


def test_temperature_fit_recovers_a_known_slope():
    rng = np.random.default_rng(11)
    n = int(600 * RATE_HZ)  # ten minutes warming from 24 to 36 °C at rest
    time_s = np.arange(n) / RATE_HZ
    temp = 24.0 + 12.0 * (1 - np.exp(-time_s / 200.0))
    temp3 = np.column_stack([temp, temp + 0.7, temp - 0.4])
    acc = np.tile([0.0, 0.0, G0], (n, 1)) + rng.normal(0, 0.02, (n, 3))
    gyr = rng.normal(0, 0.004, (n, 3))
    counts = to_counts(true_device(), acc, gyr, temp3, rng)
    cal = nominal().apply(counts)
    # Before: the nominal profile reads the drifting bias as rotation.
    assert np.ptp(cal.gyr_rad_s[:, 0]) > 0.01
    new = temperature_calibration(nominal(), time_s, cal.acc_m_s2, cal.gyr_rad_s, cal.temp_c)
    g = new["gyr"]
    np.testing.assert_allclose(
        g["temp_bias_counts_per_c"], TRUE_GYR["temp_bias_counts_per_c"], atol=0.06
    )  # 4σ: σ ≈ 6.3 counts/(√N·3.2 °C) ≈ 0.015
    np.testing.assert_allclose(g["bias_counts"], TRUE_GYR["bias_counts"], atol=0.5)
    fixed = new.apply(counts).gyr_rad_s
    assert np.max(np.abs(fixed.mean(axis=0))) < 2e-4
    first, last = fixed[: n // 10].mean(axis=0), fixed[-n // 10 :].mean(axis=0)
    assert np.max(np.abs(last - first)) < 3e-4  # no drift with temperature left
    report = new.history[-1]
    assert report["procedure"] == "temperature" and report["degree"] == 1


def test_temperature_fit_needs_a_temperature_span():
    n = 600
    with pytest.raises(_core.CoreError, match="span only"):
        temperature_calibration(
            nominal(), np.arange(n) / RATE_HZ, np.tile([0.0, 0.0, G0], (n, 1)), np.zeros((n, 3)), np.full(n, 25.0)
        )


def startup_data(rng, moving: bool):
    n = int(8 * RATE_HZ)
    time_s = np.arange(n) / RATE_HZ + rng.uniform(0, 0.003, n)
    tilt = np.deg2rad(10)
    up = np.array([0.0, np.sin(tilt), np.cos(tilt)])
    acc = np.tile(up * G0, (n, 1)) + rng.normal(0, 0.02, (n, 3))
    gyr = rng.normal(0, 0.004, (n, 3))
    if moving:  # hand-held: a 1 Hz wobble of ±10° about x
        wob = np.deg2rad(10) * np.sin(2 * np.pi * time_s)
        gyr[:, 0] += np.deg2rad(10) * 2 * np.pi * np.cos(2 * np.pi * time_s)
        acc = G0 * np.column_stack([np.zeros(n), np.sin(tilt + wob), np.cos(tilt + wob)])
    counts = to_counts(true_device(), acc, gyr, np.full((n, 3), 25.0), rng)
    cal = nominal().apply(counts)
    return time_s, cal, up


def test_startup_at_rest_gives_bias_and_down():
    rng = np.random.default_rng(5)
    time_s, cal, up = startup_data(rng, moving=False)
    r = startup_calibration(time_s, cal.acc_m_s2, cal.gyr_rad_s, window_s=5.0)
    assert r.at_rest and r.reasons == ()
    k = 0.07324 / 180 * np.pi / 2
    true_bias = -(np.array(TRUE_GYR["bias_counts"]) - 4096.0) * k  # counts_to_rad_s is negative
    np.testing.assert_allclose(r.gyr_bias_rad_s, true_bias, atol=1.5e-3)
    # "down" is opposite to the measured specific force; the nominal acc calibration is off by
    # a few per cent, so compare directions loosely.
    assert np.degrees(np.arccos(-r.down @ up)) < 5
    fixed = r.apply_to(nominal())
    np.testing.assert_allclose(fixed["gyr"]["bias_counts"], TRUE_GYR["bias_counts"], atol=2.5)
    assert fixed.history[-1]["procedure"] == "startup"


def test_startup_refuses_a_moving_window_or_warns_when_not_strict():
    rng = np.random.default_rng(6)
    time_s, cal, _ = startup_data(rng, moving=True)
    with pytest.raises(KinetrackError, match="not at rest"):
        startup_calibration(time_s, cal.acc_m_s2, cal.gyr_rad_s, window_s=5.0)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r = startup_calibration(time_s, cal.acc_m_s2, cal.gyr_rad_s, window_s=5.0, strict=False)
    assert not r.at_rest and any(issubclass(x.category, CalibrationWarning) for x in w)
    assert any("gyro std" in s for s in r.reasons)


def test_startup_input_errors():
    t = np.arange(100) / RATE_HZ
    acc = np.tile([0.0, 0.0, G0], (100, 1))
    with pytest.raises(_core.CoreError, match="deg/s"):
        startup_calibration(t, acc, np.full((100, 3), 90.0), window_s=1.0)
    with pytest.raises(_core.CoreError, match="backwards"):
        startup_calibration(t[::-1], acc, np.zeros((100, 3)), window_s=1.0)
    with pytest.raises(_core.CoreError, match="covers"):
        startup_calibration(t, acc, np.zeros((100, 3)), window_s=30.0)


def test_cli_six_position_and_startup_write_profiles(tmp_path):
    from kinetrack.cli import main

    rng = np.random.default_rng(8)
    dirs = pose_directions()
    time_s, acc, gyr = six_position_recording(rng, dirs)
    counts = to_counts(true_device(), acc, gyr, np.full((len(time_s), 3), 25.0), rng)
    rec = tmp_path / "six.npz"
    np.savez(rec, time_s=time_s, data=counts)
    out = tmp_path / "fitted.json"
    assert main(["calibrate", "six-position", str(rec), "-o", str(out)]) == 0
    fitted = load_profile(out)
    assert fitted.name == "thesis-nelson2005-six-position"
    np.testing.assert_allclose(fitted["acc"]["scale"], TRUE_ACC["scale"], rtol=2e-3)
    # The recording starts with 4 s still in the first pose: a start-up window of 3 s.
    out2 = tmp_path / "startup.json"
    assert main(["calibrate", "startup", str(rec), "-o", str(out2), "--profile", str(out), "--window-s", "3"]) == 0
    np.testing.assert_allclose(load_profile(out2)["gyr"]["bias_counts"], TRUE_GYR["bias_counts"], atol=3)
    assert [h["procedure"] for h in load_profile(out2).history] == ["six-position", "startup"]


def test_cli_errors_are_one_line(tmp_path, capsys):
    from kinetrack.cli import main

    assert main(["calibrate", "startup", str(tmp_path / "none.npz"), "-o", str(tmp_path / "x.json")]) == 2
    assert "does not exist" in capsys.readouterr().err
    rec = tmp_path / "r.npz"
    np.savez(rec, time_s=np.arange(10.0), data=np.full((10, 9), 4096))
    assert main(["calibrate", "startup", str(rec), "-o", str(tmp_path / "x.json"), "--profile", "nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown device profile 'nope'" in err and "thesis-nelson2005" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "x.json").exists()


@pytest.mark.slow
def test_startup_on_the_simulated_thesis_device_finds_its_bias():
    sim = pytest.importorskip("kinetrack.sim")
    stream = sim.simulate("rest", device="thesis-nelson2005", seed=0)
    cal = nominal().apply(stream.data)
    r = startup_calibration(stream.time_s, cal.acc_m_s2, cal.gyr_rad_s)
    assert r.at_rest
    first = stream.time_s - stream.time_s[0] < 5.0
    true_bias = np.asarray(stream.truth["gyr_bias_rad_s"])[first].mean(axis=0)
    # Noise ≈ 0.006 rad/s per sample over ~150 samples plus the 6.4e-4 rad/s count step.
    np.testing.assert_allclose(r.gyr_bias_rad_s, true_bias, atol=2e-3)


@pytest.mark.slow
def test_cli_startup_on_a_recording_directory(tmp_path):
    """Simulated thesis device → recording directory (the recorder's writer) → calibrate."""
    sim = pytest.importorskip("kinetrack.sim")
    writer_mod = pytest.importorskip("kinetrack.io.recording_writer")
    if not (hasattr(_core, "ThesisDecoder") and hasattr(_core, "encode_thesis")):
        pytest.skip("the thesis wire codec binding is not built yet")
    from kinetrack.cli import main

    stream = sim.simulate("rest", device="thesis-nelson2005", seed=1)
    rec = tmp_path / "rec"
    w = writer_mod.RecordingWriter(rec, nominal(), port="test")
    w.write(bytes(_core.encode_thesis(np.asarray(stream.ticks), np.asarray(stream.data))))
    w.finalise()
    out = tmp_path / "p.json"
    assert main(["calibrate", "startup", str(rec), "-o", str(out)]) == 0
    fitted = load_profile(out)
    assert fitted.history[-1]["at_rest"] is True
    # The fitted profile has removed the bias: at rest it reads the true rate (zero).
    first = stream.time_s - stream.time_s[0] < 5.0
    resid = fitted.apply(stream.data).gyr_rad_s[first].mean(axis=0) - np.asarray(stream.truth["gyr_rad_s"])[first].mean(
        axis=0
    )
    assert np.max(np.abs(nominal().apply(stream.data).gyr_rad_s[first].mean(axis=0))) > 5e-3
    assert np.max(np.abs(resid)) < 2e-3
