"""A gap in the stream (lost frames, a disconnect) during which the device turned: the rotation
is unknown, so kinetrack's filter restarts its tilt from the accelerometer instead of integrating
one gyro sample across the gap. Closed-form truth: flat at rest, then (unseen) tilted by 60°."""

import numpy as np

from kinetrack import _core

G = 9.80665
RATE_HZ = 100.0


def _gap_stream():
    t_before = np.arange(0.0, 5.0, 1.0 / RATE_HZ)
    t_after = np.arange(8.0, 15.0, 1.0 / RATE_HZ)
    tilt = np.radians(60.0)
    acc_before = np.tile([0.0, 0.0, G], (t_before.size, 1))
    # Tilted by +60° about x: gravity's up direction seen from the sensor.
    acc_after = np.tile([0.0, G * np.sin(tilt), G * np.cos(tilt)], (t_after.size, 1))
    time_s = np.concatenate([t_before, t_after])
    acc = np.concatenate([acc_before, acc_after])
    gyr = np.zeros_like(acc)
    truth = np.zeros((time_s.size, 4))
    truth[:, 0] = 1.0
    truth[t_before.size :] = [np.cos(tilt / 2), np.sin(tilt / 2), 0.0, 0.0]
    return time_s, gyr, acc, truth, t_before.size


def _incl_deg(quat, truth):
    return np.degrees(_core.orientation_errors(quat, truth)["inclination_rad"])


def test_tilt_is_recovered_at_once_after_a_gap():
    time_s, gyr, acc, truth, n0 = _gap_stream()
    out = _core.KinetrackFilter().run(time_s, acc, gyr)
    err = _incl_deg(out["quat"], truth)
    assert err[:n0].max() < 0.5
    assert err[n0:].max() < 0.5


def test_without_the_restart_the_gap_leaves_a_tilt_error():
    time_s, gyr, acc, truth, n0 = _gap_stream()
    out = _core.KinetrackFilter(max_gap_s=0.0).run(time_s, acc, gyr)
    err = _incl_deg(out["quat"], truth)
    # The unseen 60° are only partly corrected by the small-angle Kalman update, and stay wrong.
    assert err[n0:].mean() > 5.0 and err[-1] > 5.0


def test_bad_max_gap_is_refused():
    import pytest

    with pytest.raises(_core.CoreError, match="max_gap_s"):
        _core.KinetrackFilter(max_gap_s=-1.0)
