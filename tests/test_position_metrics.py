"""Benchmark metrics against closed forms, and the reference-trial format round trip."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack.bench import position as bp
from kinetrack.errors import FormatError
from kinetrack.io.reference_trial import ReferenceTrial, read_reference_trial, write_reference_trial


def _trial(**ref):
    t = np.arange(0, 10, 0.01)
    return ReferenceTrial(
        dataset="synthetic",
        trial="t1",
        placement="foot",
        side="left",
        sampling_rate_hz=100.0,
        loop_closed=True,
        source="test",
        licence="CC0",
        time_s=t,
        gyr_rad_s=np.zeros((len(t), 3)),
        acc_m_s2=np.tile([0, 0, 9.81], (len(t), 1)),
        ref=ref,
    )


def test_rigid_fit_removes_rotation_and_translation_exactly():
    rng = np.random.default_rng(0)
    ref = rng.uniform(-5, 5, (50, 2))
    a = 0.7
    r = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    est = ref @ r.T + [3.0, -2.0]
    np.testing.assert_allclose(bp.rigid_fit_2d(est, ref), ref, atol=1e-12)


def test_rigid_fit_never_reflects():
    ref = np.array([[0, 0], [1, 0], [1, 1], [0, 2.0]])
    mirrored = ref * [1, -1]
    fit = bp.rigid_fit_2d(mirrored, ref)
    assert np.sqrt(np.mean(np.sum((fit - ref) ** 2, axis=1))) > 0.1


def test_metrics_of_a_straight_walk_at_known_speed():
    t = np.arange(0, 10, 0.01)
    pos = np.column_stack([1.2 * t, np.zeros_like(t), np.zeros_like(t)])
    starts = np.array([1.0, 3.0, 5.0])
    trial = _trial(
        ref_time_s=t,
        ref_pos_m=pos + [0, 0.1, 0],
        ref_stride_start_s=starts,
        ref_stride_end_s=starts + 1,
        ref_stride_length_m=np.array([1.2, 1.0, np.nan]),
        ref_bout_start_s=np.array([0.0]),
        ref_bout_end_s=np.array([9.0]),
        ref_bout_speed_m_s=np.array([1.0]),
    )
    m = {k: v for k, v, _ in bp.metrics(trial, (t, pos))}
    assert m["ate_rmse_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["stride_length_mae_m"] == pytest.approx(0.1)  # errors 0 and 0.2, NaN ignored
    assert m["stride_length_bias_m"] == pytest.approx(0.1)
    assert m["walking_speed_mae_m_s"] == pytest.approx(0.2)
    assert m["loop_closure_m"] == pytest.approx(1.2 * t[-1])
    assert m["loop_closure_pct"] == pytest.approx(100.0)


def test_a_track_of_nan_has_no_metrics():
    t = np.arange(0, 10, 0.01)
    assert bp.metrics(_trial(), (t, np.full((len(t), 3), np.nan))) == []


def test_reference_trial_round_trip(tmp_path):
    t = np.arange(0, 10, 0.01)
    trial = _trial(ref_time_s=t[::10], ref_pos_m=np.zeros((100, 3)))
    trial.sensor_height_m = 0.95
    path = write_reference_trial(tmp_path / "synthetic__t1.h5", trial)
    back = read_reference_trial(path)
    assert back.name == "synthetic__t1" and back.loop_closed and back.sensor_height_m == 0.95
    np.testing.assert_array_equal(back.time_s, trial.time_s)
    np.testing.assert_array_equal(back.ref["ref_pos_m"], trial.ref["ref_pos_m"])


def test_reader_names_what_is_missing(tmp_path):
    import h5py

    p = tmp_path / "x__y.h5"
    with h5py.File(p, "w") as f:
        f.attrs["dataset"] = "x"
        f["time_s"] = np.arange(3.0)
    with pytest.raises(FormatError, match="missing .*placement"):
        read_reference_trial(p)
    (tmp_path / "junk__z.h5").write_bytes(b"not hdf5")
    with pytest.raises(FormatError, match="not a readable HDF5"):
        read_reference_trial(tmp_path / "junk__z.h5")


def test_writer_refuses_inconsistent_references(tmp_path):
    bad = _trial(ref_stride_start_s=np.array([1.0]))
    with pytest.raises(FormatError, match="without"):
        write_reference_trial(tmp_path / "a__b.h5", bad)


def test_resampling_keeps_in_band_signals_and_removes_what_would_alias():
    # 204.8 Hz with dropped samples, a 2 Hz gait-band sine plus a 45 Hz component: at 60 Hz the
    # 2 Hz sine passes and the 45 Hz one (above Nyquist, 30 Hz) is filtered, not folded to 15 Hz.
    dt = 1 / 204.8
    t = np.delete(np.arange(0, 20, dt), [500, 501, 2000])
    x = np.sin(2 * np.pi * 2.0 * t) + 0.5 * np.sin(2 * np.pi * 45.0 * t)
    trial = _trial()
    import dataclasses

    trial = dataclasses.replace(
        trial, time_s=t, gyr_rad_s=np.column_stack([x, 0 * t, 0 * t]), acc_m_s2=np.tile([0, 0, 9.81], (len(t), 1))
    )
    r = bp.resampled(trial, 60.0)
    np.testing.assert_allclose(np.diff(r.time_s), 1 / 60.0, rtol=1e-9)
    gaps = np.array([500, 2000]) * dt  # a gap is bridged linearly: no band limit can be kept there
    inner = (r.time_s > 1.0) & (r.time_s < 19.0) & np.all(np.abs(r.time_s[:, None] - gaps) > 0.2, axis=1)
    np.testing.assert_allclose(r.gyr_rad_s[inner, 0], np.sin(2 * np.pi * 2.0 * r.time_s[inner]), atol=0.02)
    assert r.sampling_rate_hz == 60.0
