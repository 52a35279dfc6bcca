"""Activity recognition: the core's tree evaluation against scikit-learn (oracle), window
features against closed-form cases, the HAPT reader, bad input; slow: subject-held-out accuracy
on HAPT labels."""

from __future__ import annotations

import gzip
import json

import numpy as np
import pytest

from kinetrack import _core, models
from kinetrack.analyse import activity_recognition as ar
from kinetrack.errors import FormatError
from kinetrack.evaluation import activity_training as at
from kinetrack.io.import_hapt import read_hapt

G = 9.80665


def test_tree_evaluation_equals_scikit_learn():
    from sklearn.ensemble import RandomForestClassifier

    rng = np.random.default_rng(0)
    X = rng.normal(size=(400, 5))
    y = (X[:, 0] + X[:, 1] ** 2 > 0.5).astype(int) + (X[:, 2] > 1).astype(int)
    rf = RandomForestClassifier(n_estimators=7, max_depth=6, random_state=0).fit(X, y)
    model = _core.TreeModel(json.dumps(models.export_forest(rf, [f"f{i}" for i in range(5)], digits=6)))
    Xt = rng.normal(size=(200, 5))
    np.testing.assert_allclose(model.predict_proba(Xt), rf.predict_proba(Xt), atol=1e-5)
    assert model.classes == [0, 1, 2]


def _static(posture_acc, seconds=20.0, rate=50.0):
    t = np.arange(int(seconds * rate)) / rate
    return t, np.tile(posture_acc, (len(t), 1)), np.zeros((len(t), 3))


def test_window_features_of_a_still_posture():
    t, a, g = _static([G, 0.0, 0.0])
    c, F = ar.windows(t, a, g)
    assert F.shape == (len(c), len(ar.FEATURE_NAMES))
    f = dict(zip(ar.FEATURE_NAMES, F[len(c) // 2]))
    assert f["acc_norm_mean_m_s2"] == pytest.approx(G)
    assert f["tilt_from_upright_rad"] == pytest.approx(0.0, abs=1e-9)  # no walking: itself
    assert f["acc_norm_std_m_s2"] == pytest.approx(0.0, abs=1e-5)
    assert f["gyr_norm_mean_rad_s"] == 0.0 and f["vertical_crossing_rate_hz"] == 0.0
    assert np.all(np.diff(c) == pytest.approx(0.32))


def _walk_then_still(tilt_rad, walk_s=30.0, still_s=30.0, rate=50.0):
    """Upright walking (x up, 1.8 Hz vertical bounce of 0.25 g) then a still posture tilted by
    `tilt_rad` about the sensor z axis."""
    t = np.arange(int((walk_s + still_s) * rate)) / rate
    walking = t < walk_s
    a = np.zeros((len(t), 3))
    a[:, 0] = G * (1 + 0.25 * np.sin(2 * np.pi * 1.8 * t) * walking)
    a[~walking] = [G * np.cos(tilt_rad), G * np.sin(tilt_rad), 0.0]
    return t, a, np.zeros_like(a)


def test_posture_relative_to_walking_and_intensity_relative_to_walking():
    tilt = np.radians(20.0)
    t, a, g = _walk_then_still(tilt)
    c, F = ar.windows(t, a, g)
    f = {n: F[:, i] for i, n in enumerate(ar.FEATURE_NAMES)}
    still = c > 40.0
    walk = (c > 5.0) & (c < 25.0)
    # The still run's gravity direction is 20° from the upright learned while walking.
    np.testing.assert_allclose(f["still_run_tilt_from_upright_rad"][still], tilt, atol=1e-3)
    np.testing.assert_allclose(f["tilt_from_upright_rad"][walk], 0.0, atol=1e-3)
    # Over ±15 s the posture is all still for windows 15 s into the still part.
    late = c > 47.0
    np.testing.assert_allclose(f["long_tilt_from_upright_rad"][late], tilt, atol=1e-3)
    # Walking windows are the reference of the walking-relative intensity (median 1); a still
    # window has none of it.
    assert np.median(f["vertical_acc_std_rel_walking"][walk]) == pytest.approx(1.0, abs=0.02)
    assert np.all(f["vertical_acc_std_rel_walking"][still] < 1e-3)
    # The vertical bounce is a sinusoid of amplitude 0.25 g: std 0.25 g / √2.
    assert np.median(f["vertical_acc_std_m_s2"][walk]) == pytest.approx(0.25 * G / np.sqrt(2), rel=0.02)


def test_tilt_against_the_neighbouring_still_runs():
    """Walk, stand, sit (pelvis 20° back), stand: a sitting window is 20° more tilted than the
    standing run before and after it; the last standing run 20° less than the sitting before."""
    rate, tilt = 50.0, np.radians(20.0)
    t = np.arange(int(90 * rate)) / rate
    a = np.tile([G, 0.0, 0.0], (len(t), 1))
    walk = t < 30
    a[walk, 0] = G * (1 + 0.25 * np.sin(2 * np.pi * 1.8 * t[walk]))
    sit = (t >= 50) & (t < 70)
    a[sit] = [G * np.cos(tilt), G * np.sin(tilt), 0.0]
    for t0 in (48.5, 69.5):  # sitting down and getting up move the trunk (2 s, 0.3 g)
        burst = (t >= t0) & (t < t0 + 2)
        a[burst, 0] += 0.3 * G * np.sin(np.pi * (t[burst] - t0))
    c, F = ar.windows(t, a, np.zeros_like(a))
    f = {n: F[:, i] for i, n in enumerate(ar.FEATURE_NAMES)}
    mid_sit = (c > 55) & (c < 65)
    np.testing.assert_allclose(f["tilt_minus_previous_still_run_rad"][mid_sit], tilt, atol=1e-3)
    np.testing.assert_allclose(f["tilt_minus_next_still_run_rad"][mid_sit], tilt, atol=1e-3)
    last = c > 76
    np.testing.assert_allclose(f["tilt_minus_previous_still_run_rad"][last], -tilt, atol=1e-3)
    np.testing.assert_allclose(f["tilt_minus_next_still_run_rad"][last], 0.0)  # none after it


def test_every_sample_gets_a_label_and_a_still_upright_phone_is_static():
    t, a, g = _static([G, 0.0, 0.0])  # HAPT phone: x up when standing
    res = ar.recognise_activities(t, a, g)
    assert res.label.shape == t.shape
    assert set(np.unique(res.label)) <= {4, 5}  # sitting or standing, never walking or lying
    assert res.probability.shape == (len(res.centre_s), 12)
    np.testing.assert_allclose(res.probability.sum(axis=1), 1.0, atol=1e-3)


def test_sequence_decoding_keeps_the_physics_on_hapt_like_input():
    """With the transition model no sample sequence jumps straight between sitting, standing and
    lying (it passes through a transition class); the per-window argmax has no such rule."""
    allowed = {
        1: {2, 3, 5},
        2: {1, 3, 5},
        3: {1, 2, 5},
        4: {8, 9},
        5: {1, 2, 3, 7, 11},
        6: {10, 12},
        7: {4},
        8: {5},
        9: {6},
        10: {4},
        11: {6},
        12: {5},
    }
    tilt = np.radians(25.0)
    t, a, g = _walk_then_still(tilt, walk_s=20.0, still_s=40.0)
    rng = np.random.default_rng(1)
    a = a + rng.normal(scale=0.02 * G, size=a.shape)
    res = ar.recognise_activities(t, a, g)
    lab = res.label
    for x, y in zip(lab[:-1], lab[1:]):
        assert x == y or y in allowed[int(x)], (x, y)
    with pytest.raises(_core.CoreError, match="transition_mean_s"):
        ar.recognise_activities(t, a, g, transition_min_s=2.0, transition_mean_s=1.0)


def test_decoding_window_probabilities_equals_recognising_from_samples():
    """`decode` is the decoding step of `recognise_activities` alone: the shipped model's window
    probabilities decoded give the same labels, under the default and under another setting."""
    t, a, g = _walk_then_still(np.radians(25.0), walk_s=20.0, still_s=40.0)
    a = a + np.random.default_rng(2).normal(scale=0.02 * G, size=a.shape)
    model = ar.load_model()
    c, F = ar.windows(t, a, g)
    prob = model.predict_proba(F)
    for params in (
        {},
        {"activity_mean_s": 20.0, "transition_min_s": 1.28, "transition_mean_s": 3.5},
        {"viterbi": False},
    ):
        want = ar.recognise_activities(t, a, g, model=model, **params)
        got = ar.decode(t, c, prob, model.classes, **params)
        np.testing.assert_array_equal(got.label, want.label)
        np.testing.assert_allclose(got.probability, want.probability)
    with pytest.raises(_core.CoreError, match="probabilities for 12 classes"):
        ar.decode(t, c, prob[:, :3], model.classes)


def test_subject_folds_and_the_worst_fold_rule():
    users = list(range(1, 22))
    f = at.folds(users, 7)
    assert sorted(u for k in f for u in k) == users and all(len(k) == 3 for k in f)
    assert at.folds(users, 21) == [[u] for u in users]  # LOSO
    with pytest.raises(ValueError):
        at.folds(users, 22)
    # "b" has the better mean but the worse worst fold; "c" ties "a" on the worst fold within
    # TIE_S and wins on its mean.
    scores = {"a": [0.90, 0.95, 0.95], "b": [0.80, 0.99, 0.99], "c": [0.8995, 0.97, 0.97]}
    assert at.choose(scores) == "c"
    assert at.choose({"a": scores["a"], "b": scores["b"]}) == "a"
    assert at.fold_score(0.96, 0.84) == pytest.approx(0.90)


def test_bad_input():
    t, a, g = _static([G, 0.0, 0.0], seconds=5)
    with pytest.raises(_core.CoreError, match="looks like g"):
        ar.recognise_activities(t, a / G, g)
    with pytest.raises(_core.CoreError, match="backwards|repeats"):
        ar.recognise_activities(t[::-1], a, g)
    with pytest.raises(_core.CoreError, match="features"):
        ar.recognise_activities(t, a, g, model=models.load("falls"))
    with pytest.raises(_core.CoreError, match="deg/s"):
        ar.recognise_activities(t, a, g + 90.0)


def test_score_definitions():
    true = np.array([1, 1, 4, 7, 7, 8, -1])
    pred = np.array([1, 2, 4, 7, 8, 8, 7])
    s = at.score(true, pred)
    assert s["accuracy"] == pytest.approx(2 / 3)
    # class 7: tp 1, fn 1, fp 0 (the -1 sample does not count) → 2/3; class 8: tp 1, fp 1 → 2/3
    assert s["transition_macro_f1"] == pytest.approx(2 / 3)
    # Counts add up over users: the pooled score of two halves is the score of the whole.
    pooled = at.score_counts(at.counts(true[:3], pred[:3]) + at.counts(true[3:], pred[3:]))
    assert pooled == s


def test_hapt_reader(tmp_path):
    p = tmp_path / "h.csv.gz"
    rows = ["user,session,sample,acc_x_g,acc_y_g,acc_z_g,gyr_x_rad_s,gyr_y_rad_s,gyr_z_rad_s,label"]
    rows += [f"3,1,{i},1.0,0,0,0.1,0,0,{5 if i < 3 else 7}" for i in range(5)]
    rows += [f"3,2,{i},0,1.0,0,0,0,0,-1" for i in range(4)]
    with gzip.open(p, "wt") as f:
        f.write("\n".join(rows) + "\n")
    s = read_hapt(p)
    assert [x.name for x in s] == ["user03_s01", "user03_s02"]
    assert s[0].acc_m_s2[0] == pytest.approx([G, 0, 0]) and s[0].time_s[1] == pytest.approx(0.02)
    assert list(s[0].label) == [5, 5, 5, 7, 7]
    bad = tmp_path / "bad.csv"
    bad.write_text("user,session\n1,1\n")
    with pytest.raises(FormatError, match="missing HAPT columns"):
        read_hapt(bad)


@pytest.mark.slow
def test_held_out_subjects_on_hapt(data_root):
    sessions = read_hapt(data_root / "hapt" / "hapt_train_subjects.csv.gz")
    users = sorted({s.user for s in sessions})
    held = users[::7]
    rows = [r for r in at.training_windows([s for s in sessions if s.user not in held])]
    rf = at.fit_forest(np.vstack([r[1] for r in rows]), np.concatenate([r[2] for r in rows]))
    model = at.to_model(rf)
    true, pred = [], []
    for s in (s for s in sessions if s.user in held):
        true.append(s.label)
        pred.append(ar.recognise_activities(s.time_s, s.acc_m_s2, s.gyr_rad_s, model=model).label)
    sc = at.score(np.concatenate(true), np.concatenate(pred))
    # 7-fold subject CV over all 21 users: see docs/activity-recognition.md. These three users
    # scored 0.97-0.99 accuracy there; the bounds leave room for the single fold's training set.
    assert sc["accuracy"] > 0.92
    assert sc["transition_macro_f1"] > 0.75
