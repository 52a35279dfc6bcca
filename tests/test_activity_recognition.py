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
    assert f["acc_mean_x_m_s2"] == pytest.approx(G)
    assert f["acc_norm_std_m_s2"] == pytest.approx(0.0, abs=1e-5)
    assert f["gyr_norm_mean_rad_s"] == 0.0 and f["vertical_crossing_rate_hz"] == 0.0
    assert np.all(np.diff(c) == pytest.approx(0.32))


def test_every_sample_gets_a_label_and_a_still_upright_phone_is_static():
    t, a, g = _static([G, 0.0, 0.0])  # HAPT phone: x up when standing
    res = ar.recognise_activities(t, a, g)
    assert res.label.shape == t.shape
    assert set(np.unique(res.label)) <= {4, 5}  # sitting or standing, never walking or lying
    assert res.probability.shape == (len(res.centre_s), 12)
    np.testing.assert_allclose(res.probability.sum(axis=1), 1.0, atol=1e-3)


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
    s = ar.score(true, pred)
    assert s["accuracy"] == pytest.approx(2 / 3)
    # class 7: tp 1, fn 1, fp 0 (the -1 sample does not count) → 2/3; class 8: tp 1, fp 1 → 2/3
    assert s["transition_macro_f1"] == pytest.approx(2 / 3)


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
    rows = [r for r in ar.training_windows([s for s in sessions if s.user not in held])]
    rf = ar.fit_forest(np.vstack([r[1] for r in rows]), np.concatenate([r[2] for r in rows]))
    model = ar.to_model(rf)
    true, pred = [], []
    for s in (s for s in sessions if s.user in held):
        true.append(s.label)
        pred.append(ar.recognise_activities(s.time_s, s.acc_m_s2, s.gyr_rad_s, model=model).label)
    sc = ar.score(np.concatenate(true), np.concatenate(pred))
    # Measured with 7-fold subject CV: 0.921 accuracy, 0.823 transition macro-F1 (see docs).
    assert sc["accuracy"] > 0.85
    assert sc["transition_macro_f1"] > 0.7
