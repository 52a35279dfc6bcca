"""Fall detector against simulator ground truth (impact time, long lie), at full fidelity and
reduced to the thesis device (clipped at ±1.7 g, irregular ≈30 Hz); streaming = batch; bad
input; the SisFall importer on a tiny synthetic folder."""

from __future__ import annotations

import gzip
import re

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.analyse import falls
from kinetrack.errors import FormatError
from kinetrack.evaluation import falls_cv
from kinetrack.evaluation import falls_training as ft
from kinetrack.io import import_sisfall
from kinetrack.sim import scenario, thesis_device

G = 9.80665


def _impact(m) -> float:
    return next(e["peak_time_s"] for e in m.events if e["type"] == "impact")


@pytest.fixture(scope="module")
def fall_motion():
    return scenario("fall", seed=0, lie_s=70.0, direction="sideways")


def test_simulated_fall_and_long_lie_full_rate(fall_motion):
    m = fall_motion
    r = falls.detect_falls(m.time_s[::10], m.acc_m_s2[::10], m.gyr_rad_s[::10])  # 100 Hz
    assert len(r.falls) == 1
    assert abs(r.falls[0]["time_s"] - _impact(m)) < 0.1
    assert r.falls[0]["confidence"] >= falls.load_model().metadata["alarm_probability"]
    assert len(r.long_lies) == 1
    assert r.long_lies[0]["time_s"] == pytest.approx(r.falls[0]["time_s"] + 60.0, abs=0.05)


def test_saturated_fall_on_the_thesis_device(fall_motion):
    m = fall_motion
    t, a, g, _ = thesis_device.reduce(m.time_s, m.acc_m_s2, m.gyr_rad_s, seed=1)
    # The impact is beyond what the part measures: it clips.
    assert np.max(np.abs(a)) >= thesis_device.ACC_RANGE_M_S2 * (1 - 1e-12)
    assert np.max(np.linalg.norm(m.acc_m_s2, axis=1)) > 3 * G
    r = falls.detect_falls(t, a, g)
    assert len(r.falls) == 1 and abs(r.falls[0]["time_s"] - _impact(m)) < 0.15
    assert len(r.long_lies) == 1


@pytest.mark.parametrize("name", ["walking", "sit-stand-lie"])
def test_no_alarm_in_daily_activities(name):
    m = scenario(name, seed=0)
    tt, at, gt, _ = thesis_device.reduce(m.time_s, m.acc_m_s2, m.gyr_rad_s)
    for t, a, g in ((m.time_s[::10], m.acc_m_s2[::10], m.gyr_rad_s[::10]), (tt, at, gt)):
        assert falls.detect_falls(t, a, g).falls == []


def test_streaming_in_chunks_with_state_equals_batch(fall_motion):
    m = fall_motion
    t, a, g = m.time_s[::10], m.acc_m_s2[::10], m.gyr_rad_s[::10]
    whole = falls.detect_falls(t, a, g)
    s1 = falls.FallStream()
    events = []
    cuts = [0, 777, 1503, 1520, 4000, len(t)]
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        # Every chunk goes through a saved and restored state (a restart of the live monitor).
        s2 = falls.FallStream()
        s2.set_state(s1.get_state())
        events += s2.update(t[lo:hi], a[lo:hi], g[lo:hi])
        s1 = s2
    assert events == whole.events


def test_bad_input_is_a_clear_error():
    t = np.arange(10) * 0.01
    a = np.tile([0.0, 0.0, G], (10, 1))
    g = np.zeros((10, 3))
    with pytest.raises(_core.CoreError, match="deg/s"):
        falls.detect_falls(t, a, g + 100.0)
    with pytest.raises(_core.CoreError, match="backwards|repeats"):
        falls.detect_falls(t[::-1], a, g)
    with pytest.raises(_core.CoreError, match="samples"):
        falls.detect_falls(t[:5], a, g)
    with pytest.raises(_core.CoreError, match="unknown"):
        falls.detect_falls(t, a, g, no_such_parameter=1.0)
    with pytest.raises(_core.CoreError, match="model"):
        _core.TreeModel('{"format": "other"}')
    with pytest.raises(_core.CoreError, match="state"):
        falls.FallStream().set_state({"t": [0.0], "acc": [], "gyr": [], "pending": []})


def test_shipped_model_is_small_and_documented():
    m = falls.load_model()
    # The model reads a subset of the detector's features by name (its recipe's).
    assert set(m.feature_names) <= set(falls.FEATURE_NAMES) and m.classes == [0, 1]
    assert m.metadata["recipe"] in falls_cv.RECIPES
    assert m.feature_names == list(falls_cv.RECIPES[m.metadata["recipe"]].features)
    assert 0.0 < m.metadata["alarm_probability"] < 1.0
    path = falls.models.model_path("falls")
    assert path.stat().st_size < 3e6
    assert (path.parent / "MODEL_CARD.md").is_file()


def _posed_stream(n_poses: int, offset_m_s2, scale):
    """Still poses (4 s each) in `n_poses` orientations spread over the sphere, moved between
    (0.5 s), read by an accelerometer with the given offset and per-axis scale error; each
    pose and the move after it is one trial (as SisFall's trials are concatenated)."""
    rng = np.random.default_rng(3)
    dirs = [[0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [1, 1, 1], [-1, 1, -1]]
    rate = 100.0
    acc, gyr = [], []
    for d in dirs[:n_poses]:
        d = np.asarray(d, float) / np.linalg.norm(d)
        acc.append(np.tile(G * d, (400, 1)) + rng.normal(0, 0.01, (400, 3)))
        gyr.append(rng.normal(0, 0.002, (400, 3)))
        acc.append(G * d + rng.normal(0, 3.0, (50, 3)))
        gyr.append(rng.normal(0, 1.0, (50, 3)))
    true = np.vstack(acc)
    t = np.arange(len(true)) / rate
    read = true / np.asarray(scale) + np.asarray(offset_m_s2)
    names = [f"D01_SA99_R{k + 1:02d}" for k in range(n_poses)]
    start = np.arange(n_poses) * 450 / rate
    st = import_sisfall.SubjectStream(
        "SA99", t, read, np.vstack(gyr), names, ["D01"] * n_poses, start, start + 450 / rate
    )
    return st, true


def test_self_calibration_recovers_a_known_accelerometer_error():
    offset, scale = [0.7, -0.2, -1.6], [0.97, 1.02, 1.01]
    st, true = _posed_stream(8, offset, scale)
    cal, rep = ft.self_calibrate(st)
    assert rep["calibrated"] and rep["n_poses"] == 8 and rep["trials_calibrated"] == 8
    for tr in rep["per_trial"]:
        # Each trial is fitted on the other seven trials' poses, never on its own.
        assert tr["calibrated"] and tr["n_poses"] == 7
        assert tr["offset_m_s2"] == pytest.approx(offset, abs=0.03)
        assert tr["scale"] == pytest.approx(scale, abs=0.006)
    assert np.abs(cal.acc_m_s2 - true).max() < 0.1
    assert rep["held_out_pose_rms_after_m_s2"] < 0.02 < rep["held_out_pose_rms_before_m_s2"]
    assert cal.trials == st.trials and cal.gyr_rad_s is st.gyr_rad_s


def test_self_calibration_never_uses_the_trial_itself():
    """Changing one trial's samples leaves that trial's own correction (b, T) unchanged: the
    corrected samples move by exactly T·Δ, as a calibration fitted elsewhere would."""
    offset, scale = [0.7, -0.2, -1.6], [0.97, 1.02, 1.01]
    st, _ = _posed_stream(8, offset, scale)
    cal, rep = ft.self_calibrate(st)
    delta = np.array([0.5, -0.3, 0.8])
    rows = ft.trial_of(st, st.time_s) == 2
    import dataclasses

    moved = dataclasses.replace(st, acc_m_s2=st.acc_m_s2 + np.where(rows[:, None], delta, 0.0))
    cal2, rep2 = ft.self_calibrate(moved)
    T = np.diag(rep["per_trial"][2]["scale"])
    # (pose means are running sums over the whole stream: equal to rounding, not bit for bit)
    assert rep2["per_trial"][2]["offset_m_s2"] == pytest.approx(rep["per_trial"][2]["offset_m_s2"], abs=1e-9)
    np.testing.assert_allclose(
        cal2.acc_m_s2[rows] - cal.acc_m_s2[rows], np.tile(delta @ T.T, (rows.sum(), 1)), atol=1e-8
    )
    # ... while the other trials' fits, which do use trial 2's pose, change.
    shift = np.subtract(rep2["per_trial"][0]["offset_m_s2"], rep["per_trial"][0]["offset_m_s2"])
    assert np.abs(shift).max() > 0.01


def test_too_few_poses_in_the_other_trials_leave_the_stream_as_read():
    offset, scale = [0.7, -0.2, -1.6], [0.97, 1.02, 1.01]
    # Six poses: every trial's other trials hold five, too few for offset and scale.
    st, _ = _posed_stream(6, offset, scale)
    same, rep = ft.self_calibrate(st)
    assert not rep["calibrated"] and same is st and rep["trials_calibrated"] == 0
    assert rep["uncalibrated_trials"] == st.trials
    assert "NOT calibrated" in ft.describe_calibration(rep)


def test_thesis_device_calibration_is_fitted_on_the_reduced_stream():
    """The reduction clips at ±1.7 g and resamples at ≈30 Hz; the fit is on those samples:
    the reported poses are found in the reduced stream and its samples come out corrected."""
    offset, scale = [0.7, -0.2, -1.6], [0.97, 1.02, 1.01]
    st, true = _posed_stream(8, offset, scale)
    t, a, g, rep = ft.reduce_stream(st, seed=1)
    raw_t, raw_a, _, none = ft.reduce_stream(st, seed=1, calibrate=False)
    assert none is None and np.array_equal(t, raw_t)
    assert rep["trials_calibrated"] == 8 and rep["held_out_pose_rms_after_m_s2"] < 0.03
    still = np.linalg.norm(np.diff(a, axis=0), axis=1) < 0.2  # inside the still poses
    err_after = np.abs(np.linalg.norm(a[1:][still], axis=1) - G)
    err_before = np.abs(np.linalg.norm(raw_a[1:][still], axis=1) - G)
    assert np.median(err_after) < 0.05 < np.median(err_before)


@pytest.mark.slow
def test_simulated_patient_day_fall_and_long_lie():
    """The patient simulator's kinematic day (nights, sitting, walks, a forward fall, 120 s on
    the floor, getting up): one fall alarm at the true impact, a long lie 60 s later, nothing
    else all day — at 200 Hz and on the thesis device."""
    from kinetrack.sim.scenarios import SCENARIOS

    if "patient-day" not in SCENARIOS:
        pytest.skip("the kinematic patient-day scenario (sim.patient.patient_motion) is not in this tree")
    m = scenario("patient-day", seed=0)
    impact = next(e["impact_time_s"] for e in m.events if e["type"] == "fall")
    tt, at, gt, _ = thesis_device.reduce(m.time_s, m.acc_m_s2, m.gyr_rad_s, seed=0)
    for t, a, g in ((m.time_s, m.acc_m_s2, m.gyr_rad_s), (tt, at, gt)):
        r = falls.detect_falls(t, a, g)
        assert [e["kind"] for e in r.events] == ["fall", "long_lie"], r.events
        assert abs(r.falls[0]["time_s"] - impact) < 0.1
        assert r.long_lies[0]["time_s"] == pytest.approx(impact + 60.0, abs=0.1)


def test_fast_rendered_patient_fall_is_detected():
    """sim.patient.render_day's fall (since its impact is a half-sine whose impulse stops the
    descent; it was a 60 ms ring the detector rightly missed, see docs/falls.md)."""
    from kinetrack.sim.patient import plan_days, render_day

    d = render_day(plan_days(1, seed=0, fall_day=0, day_fraction=0.01)[0], seed=0)
    impact = next(e["time_s"] for e in d.events if e["type"] == "fall")
    r = falls.detect_falls(d.time_s, d.acc_m_s2, d.gyr_rad_s)
    assert len(r.falls) == 1 and abs(r.falls[0]["time_s"] - impact) < 0.15


def _write_trial(path, rows):
    text = "".join(",".join(f"{v:4d}" for v in r) + ";\n" for r in rows)
    with gzip.open(path, "wt") as f:
        f.write(text)


def test_sisfall_reader_units_and_concatenation(tmp_path):
    sub = tmp_path / "SA99"
    sub.mkdir()
    # ADXL345: 256 counts = 1 g (32 g / 8192); ITG3200: 16.384 counts = 1 °/s.
    _write_trial(sub / "D01_SA99_R01.txt.gz", [[0, -256, 0, 164, 0, 0, 0, 0, 0]] * 400)
    _write_trial(sub / "F01_SA99_R01.txt.gz", [[256, 0, 0, 0, 0, 0, 0, 0, 0]] * 200)
    st = import_sisfall.read_subject(sub)
    assert st.acc_m_s2[0] == pytest.approx([0.0, -G, 0.0])
    assert np.rad2deg(st.gyr_rad_s[0, 0]) == pytest.approx(164 / 16.384)
    assert st.trials == ["D01_SA99_R01", "F01_SA99_R01"]
    assert list(st.start_s) == [0.0, 2.0] and list(st.end_s) == [2.0, 3.0]
    assert list(st.is_fall) == [False, True] and np.all(np.diff(st.time_s) > 0)
    (sub / "D02_SA99_R01.txt").write_text("1,2,3;\n")
    with pytest.raises(FormatError, match="9 integers"):
        import_sisfall.read_subject(sub)


@pytest.mark.slow
def test_held_out_sisfall_subject(data_root):
    """Retrained without SA02 by the shipped model's recipe (its metadata names the recipe and
    the training subjects), judged on SA02's stream at the shipped threshold (chosen by
    leave-one-subject-out on those subjects, docs/falls.md)."""
    meta = falls.load_model().metadata
    rec = falls_cv.recipe(meta["recipe"])
    subjects = re.findall(r"\bS[AE]\d\d\b", meta["training_data"])
    assert "SA02" in subjects, meta["training_data"]
    folders = import_sisfall.subjects(data_root / "sisfall")
    streams = {f.name: import_sisfall.read_subject(f) for f in folders if f.name in subjects}  # as read
    if set(streams) != set(subjects):
        pytest.skip(f"SisFall subjects {sorted(set(subjects) - set(streams))} of the model's recipe not in the data")
    cands = {}
    for name, st in streams.items():
        if name != "SA02":
            cands.update(ft.variant_candidates(st))  # calibrated leave-one-trial-out
    rf = falls_cv.fit(rec, cands, lambda k: True)
    model = falls_cv.to_model(rec, rf, {"alarm_probability": meta["alarm_probability"]})
    for thesis in (False, True):
        r = ft.evaluate_stream(streams["SA02"], model, as_thesis_device=thesis)
        assert r["falls"] == 75
        # Leave-one-subject-out with this recipe (200-tree forests on the same folds, seed 0):
        # 75/75 at 200 Hz, 71/75 on the thesis device, no false alarm.
        assert r["falls_detected"] >= 70, r["missed"]
        assert r["false_alarms"] <= 1, r["alarmed_adl"]


def _one_split_model(names, feature, threshold):
    """A one-tree model over `names` that says fall (p = 1) when names[feature] > threshold."""
    import json

    tree = {
        "feature": [feature, -2, -2],
        "threshold": [threshold, 0.0, 0.0],
        "left": [1, -1, -1],
        "right": [2, -1, -1],
        "value": [[], [1.0, 0.0], [0.0, 1.0]],
    }
    doc = {"format": "kinetrack-tree-ensemble", "feature_names": names, "classes": [0, 1], "trees": [tree]}
    return _core.TreeModel(json.dumps(doc))


def test_model_reads_a_subset_of_the_features_by_name(fall_motion):
    """A model names the features it reads (any subset, any order): its probabilities are those
    of its tree applied to the detector's features of those names."""
    m = fall_motion
    t, a, g = m.time_s[::10], m.acc_m_s2[::10], m.gyr_rad_s[::10]
    plain = falls.detect_falls(t, a, g, model=None)
    k = falls.FEATURE_NAMES.index("rotation_rad")
    cut = float(np.median(plain.candidate_features[:, k])) if len(plain.candidate_time_s) > 1 else 0.5
    model = _one_split_model(["peak_acc_capped_m_s2", "rotation_rad"], 1, cut)
    r = falls.detect_falls(t, a, g, model=model, alarm_probability=0.5)
    np.testing.assert_array_equal(r.candidate_probability, (plain.candidate_features[:, k] > cut).astype(float))
    assert len(r.falls) == int(np.sum(plain.candidate_features[:, k] > cut))
    with pytest.raises(_core.CoreError, match="not one of the fall detector"):
        falls.detect_falls(t, a, g, model=_one_split_model(["no_such_feature"], 0, 0.0))


def _fake_subject(name, n_falls, fall_p, adl_p):
    """Candidates of a subject with one fall trial per fall probability and one ADL trial per
    ADL probability (each trial 100 s), as falls_cv.score reads them."""
    import types

    codes = ["F01"] * n_falls + ["D01"] * len(adl_p)
    start = np.arange(len(codes)) * 100.0
    st = types.SimpleNamespace(
        trials=[f"{c}_{name}_R{i:02d}" for i, c in enumerate(codes)],
        codes=codes,
        start_s=start,
        end_s=start + 100.0,
        is_fall=np.array([c.startswith("F") for c in codes]),
    )
    p = np.concatenate([fall_p, adl_p])
    c = ft.SubjectCandidates(
        name,
        name.startswith("SE"),
        start + 50.0,
        np.zeros((len(p), len(falls.FEATURE_NAMES))),
        np.array([1] * n_falls + [0] * len(adl_p)),
        np.arange(len(p)),
        st,
    )
    return c, p


def test_threshold_rule_best_on_the_worst_fold():
    """Two subjects: A's 90 falls score 0.9, B's falls 0.9 except 2 of 10 at 0.5; an ADL of A at
    0.6. Pooled sensitivity 0.97 of 100 falls tolerates B's two misses, so the pooled rule picks
    the highest threshold (0.9) while the worst-fold rule (B ≥ 0.9 sensitivity) must keep B's
    0.5 falls: 0.5; the false alarm at 0.6 is counted in A's score."""
    a, pa = _fake_subject("SA90", 90, np.full(90, 0.9), np.array([0.6, 0.1]))
    b, pb = _fake_subject("SA91", 10, np.r_[np.full(8, 0.9), 0.5, 0.5], np.array([0.1]))
    cands = {(s, v): c for v in falls_cv.EVAL_VARIANTS for s, c in (("SA90", a), ("SA91", b))}
    probs = {(s, v): p for v in falls_cv.EVAL_VARIANTS for s, p in (("SA90", pa), ("SA91", pb))}
    assert falls_cv.choose_threshold(cands, probs, "pooled") == 0.9
    assert falls_cv.choose_threshold(cands, probs, "worst-fold") == 0.5
    r = falls_cv.score(a, pa, 0.5)
    assert r["false_alarms"] == 1 and r["falls_detected"] == 90 and r["adl_hours"] == pytest.approx(200 / 3600)
    assert r["false_alarm_list"][0]["trial"] == "D01_SA90_R90"


def test_bench_summary_names_the_worst_subject(capsys):
    from kinetrack.bench.falls import summarise

    def res(falls_, det, fa, hours):
        return dict(
            falls=falls_,
            falls_detected=det,
            adl_trials=10,
            adl_trials_clean=10 - fa,
            false_alarms=fa,
            adl_hours=hours,
            alarmed_adl=[f"D10_X_R0{i}" for i in range(fa)],
        )

    per = {"SA01": res(75, 74, 1, 0.5), "SE01": res(0, 0, 2, 0.25), "SE02": res(0, 0, 0, 0.25)}
    recs = summarise("sisfall", "m", per, {}, {"SA01"})
    worst = next(r for r in recs if r["metric"] == "worst_subject_false_alarms_per_hour")
    assert worst["trial"] == "SE01" and worst["value"] == pytest.approx(8.0)
    fah = {r["trial"]: r["value"] for r in recs if r["metric"] == "false_alarms_per_hour"}
    assert (
        fah["older"] == pytest.approx(4.0) and fah["young"] == pytest.approx(2.0) and fah["all"] == pytest.approx(3.0)
    )
    assert fah["held_out"] == pytest.approx(4.0)
    by = next(r for r in recs if r["metric"] == "false_alarms_by_activity")
    assert by["by_code"] == {"D10": 3}
    assert "worst subject SE01" in capsys.readouterr().out
