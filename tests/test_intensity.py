"""ENMO, intensity bands, non-wear, bouts and L5/M10 against closed-form cases."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack import _core

G = 9.80665


def test_enmo_closed_form_and_absolute_epochs():
    t = 2.5 + np.arange(1000) * 0.01  # starts mid-epoch: epochs on the absolute 5-s grid
    a = np.zeros((1000, 3))
    a[:, 2] = np.where(np.arange(1000) % 2 == 0, 1.3, 0.9) * G
    e = _core.enmo_epochs(t, a, 5.0)
    assert list(e["index"]) == [0, 1, 2]
    assert list(e["n_samples"]) == [250, 500, 250]
    assert np.allclose(e["enmo_mg"], 150.0)


def test_bands_hildebrand():
    b = _core.intensity_bands([0.0, 47.4, 69.0, 69.1, 300.0], [47.4, 69.1, 258.7])
    assert list(b) == [0, 1, 1, 2, 3]


def test_no_wear_recording_is_all_nonwear_and_worn_is_not():
    fs = 10.0
    t = np.arange(int(3 * 3600 * fs)) / fs
    still = np.tile([0.0, 0.0, G], (len(t), 1)) + np.random.default_rng(0).normal(0, 0.002, (len(t), 3))
    acc = _core.NonwearAccumulator()
    for s in range(0, len(t), 50000):  # chunks cut anywhere
        acc.add(t[s : s + 50000], still[s : s + 50000])
    _, _, flag = acc.result()
    assert flag.all()
    worn = still + 0.5 * np.sin(2 * np.pi * 0.5 * t)[:, None] * np.array([1.0, 0.7, 0.3])
    acc = _core.NonwearAccumulator()
    acc.add(t, worn)
    assert not acc.result()[2].any()


def test_a_gap_is_not_non_wear():
    # Two still half-hours separated by a 2-h gap: no full hour of evidence.
    t = np.concatenate([np.arange(0, 1800, 1.0), np.arange(9000, 10800, 1.0)])
    a = np.tile([0.0, 0.0, G], (len(t), 1))
    acc = _core.NonwearAccumulator()
    acc.add(t, a)
    assert not acc.result()[2].any()


def test_bouts_and_l5_m10():
    f = np.zeros(200, bool)
    f[10:140] = True
    f[50] = False
    assert _core.condition_bouts(f, 5.0, 600.0, 0.8).tolist() == [[10, 139]]
    v = np.r_[np.full(10, 5.0), np.full(5, 1.0), np.full(10, 9.0)]
    r = _core.least_most_active(v, 5)
    assert (r["least_start"], r["least_mean"], r["most_mean"]) == (10, 1.0, 9.0)
    with pytest.raises(_core.CoreError):
        _core.condition_bouts(f, 5.0, 600.0, 1.5)
