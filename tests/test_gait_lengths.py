"""Stride length and walking speed of the trunk step model: the pendulum length from what is
known of the person, the bench's per-bout scoring and its leave-subjects-out choice of the
pendulum factor K (closed forms), and, on the Mobilise-D lab trials, kinetrack beside mobgap."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.analyse import gait
from kinetrack.analyse.activity import analyse_arrays
from kinetrack.bench import gait_lengths as gl
from kinetrack.errors import KinetrackError
from kinetrack.evaluation import gait_scoring as gait_eval
from test_gait_speed import walk_recording


def test_pendulum_length_comes_from_the_sensor_then_the_body_height_then_the_population():
    assert gait.pendulum_length_m(0.97, 1.80) == (0.97, "sensor_height")
    length, src = gait.pendulum_length_m(None, 1.70)
    assert src == "body_height" and length == pytest.approx(gait.SENSOR_HEIGHT_PER_BODY_HEIGHT * 1.70)
    assert gait.pendulum_length_m() == (gait.DEFAULT_SENSOR_HEIGHT_M, "population_default")
    with pytest.raises(KinetrackError, match="cm instead of m"):
        gait.pendulum_length_m(None, 175.0)
    with pytest.raises(KinetrackError, match="sensor_height_m"):
        gait.pendulum_length_m(float("nan"), None)


def test_body_height_alone_gives_the_lengths_of_the_sensor_height_it_implies():
    t, acc, gyr, quat, truth = walk_recording([(40.0, 110.0, 0.65)])
    sensor_m = 0.95
    by_sensor = analyse_arrays(t, acc, gyr, quat, sensor_height_m=sensor_m)
    by_height = analyse_arrays(t, acc, gyr, quat, height_m=sensor_m / gait.SENSOR_HEIGHT_PER_BODY_HEIGHT)
    unknown = analyse_arrays(t, acc, gyr, quat)
    np.testing.assert_allclose(by_height.bouts["stride_length_m"], by_sensor.bouts["stride_length_m"], rtol=1e-9)
    assert by_sensor.bouts["stride_length_m"][0] == pytest.approx(truth[0]["stride_m"], rel=0.03)
    # What the lengths rest on is said per bout and in the parameters.
    assert not by_sensor.bouts["pendulum_length_assumed"].any()
    assert by_height.bouts["pendulum_length_assumed"].all() and unknown.bouts["pendulum_length_assumed"].all()
    np.testing.assert_allclose(unknown.bouts["pendulum_length_m"], gait.DEFAULT_SENSOR_HEIGHT_M)
    assert [r.params["pendulum_length_source"] for r in (by_sensor, by_height, unknown)] == [
        "sensor_height",
        "body_height",
        "population_default",
    ]
    # The pendulum model: lengths scale with √l for the same excursion.
    ratio = unknown.bouts["stride_length_m"][0] / by_sensor.bouts["stride_length_m"][0]
    assert ratio == pytest.approx(np.sqrt(gait.DEFAULT_SENSOR_HEIGHT_M / sensor_m), rel=0.01)


def test_per_bout_scoring_closed_forms():
    m = gait_eval.per_bout_mean([0.5, 1.5, 2.5, 9.0], [1.0, 2.0, np.nan, 5.0], [0.0, 2.0, 20.0], [2.0, 3.0, 21.0])
    np.testing.assert_array_equal(m[:1], [1.5])
    assert np.isnan(m[1]) and np.isnan(m[2])
    mae, found = gait_eval.bout_mae([1.1, np.nan, 0.7, 2.0], [1.0, 1.2, 0.8, np.nan])
    assert mae == pytest.approx(0.1) and found == pytest.approx(2 / 3)


def _subject(k_true: float, unit_sl: list[float], dur_s: float = 10.0):
    """One synthetic subject whose reference is exactly k_true × its unit-K bouts."""
    u = np.asarray(unit_sl)
    tr = {"ref_bout_stride_length_m": k_true * u, "ref_bout_speed_m_s": k_true * u / 2.0}
    return [tr], [{"stride_length_m": u, "walking_speed_m_s": u / 2.0}]


def test_k_is_chosen_on_the_worst_subject_and_held_out():
    # Two subjects whose best factors are 1.10 and 1.20: the minimax K lies between, nearer
    # the subject with the longer strides (its errors grow faster with K); held out, each
    # subject gets the other's factor.
    subjects = {"a": _subject(1.10, [1.2, 1.0]), "b": _subject(1.20, [0.9, 1.1])}
    k = gl.choose_k(subjects, ["a", "b"])
    assert 1.10 < k < 1.20
    assert gl.choose_k(subjects, ["a"]) == pytest.approx(1.10)
    cv = gl.leave_subjects_out(subjects)
    assert cv["a"]["k_held_out"] == pytest.approx(1.20) and cv["b"]["k_held_out"] == pytest.approx(1.10)
    assert cv["a"]["stride_length_mae_m_held_out"] == pytest.approx(0.1 * np.mean([1.2, 1.0]))
    assert cv["a"]["k_in_sample"] == k


@pytest.mark.slow
def test_lab_trials_stride_and_speed_beside_mobgap(data_root):
    """On both Mobilise-D lab participants, per bout, kinetrack's stride length and walking
    speed are closer to the INDIP than mobgap's pipeline in the same run, and the shipped K is
    the leave-subjects-out choice over the full-rate sensor and the thesis device together,
    the same whichever participant is held out."""
    from kinetrack.bench import gait as bench

    trials = [bench.load_trial(p) for p in sorted((data_root / "reference-trials").glob("mobgap-lab__*.h5"))]
    quats = [bench.kinetrack_quat(tr) for tr in trials]
    ics = [bench.kinetrack_ics(tr, q) for tr, q in zip(trials, quats)]
    recs = gl.length_records(trials, {"kinetrack": ics}, quats, with_mobgap=True)
    thesis = [bench.as_thesis_device(tr)[0] for tr in trials]
    tq = [bench.kinetrack_quat(tr) for tr in thesis]
    recs += gl.joint_k_records(
        {
            "full": (trials, ics, quats),
            "thesis-device": (thesis, [bench.kinetrack_ics(t, q) for t, q in zip(thesis, tq)], tq),
        }
    )
    v = {(r["method"], r["trial"], r["metric"]): r["value"] for r in recs}
    shipped = _core.pdr_default_params()["k_factor"]
    assert v[("kinetrack", "all", "k_joint_in_sample")] == pytest.approx(shipped)
    for s in ("ha001", "ms001"):
        for metric in ("stride_length_mae_m", "walking_speed_mae_m_s"):
            ours, peer = v[("kinetrack", f"subject:{s}", metric)], v[("mobgap-ionescu", f"subject:{s}", metric)]
            assert ours < peer, (s, metric, ours, peer)
        assert v[("kinetrack", f"subject:{s}", "k_joint_held_out")] == pytest.approx(shipped, abs=0.02)
    # The healthy participant's bouts within the stride-length goal region (≤ 0.08 m).
    assert v[("kinetrack", "subject:ha001", "stride_length_mae_m")] <= 0.08


def test_contact_detector_choice_keeps_cadence_then_takes_the_best_worst_fold():
    from kinetrack.bench import gait_ic_cv as cv

    grid = cv.settings()
    folds = [("full", "a"), ("full", "b")]
    shipped = {f: {"ic_f1": 0.8, "step_count_error_pct": 4.0, "cadence_mare_found_bouts_pct": 3.0} for f in folds}

    def fig(p, fold):
        # A lower prominence counts steps better but, with a 2.5-Hz corner, spoils cadence;
        # subject b's step error is larger everywhere (it is the worst fold).
        steps = 4.0 * p["min_prominence_m_s2"] / 0.8 + (1.0 if fold[1] == "b" else 0.0)
        cad = 9.0 if p["cutoff_hz"] == 2.5 else 3.0
        return {"ic_f1": 0.8, "step_count_error_pct": steps, "cadence_mare_found_bouts_pct": cad}

    figs = [{f: fig(p, f) for f in folds} for p in grid]
    chosen = grid[cv.choose(figs, shipped, folds)]
    assert chosen["min_prominence_m_s2"] == min(cv.GRID["min_prominence_m_s2"]) and chosen["cutoff_hz"] != 2.5
    # All settings equal: the shipped one is kept.
    flat = [{f: dict(shipped[f]) for f in folds} for _ in grid]
    default = {k: v for k, v in _core.ic_default_params().items() if k in cv.GRID}
    assert grid[cv.choose(flat, shipped, folds)] == default


def test_a_session_takes_the_persons_height_for_step_lengths():
    from kinetrack.session import Session, SessionSettings

    t, acc, gyr, _, _ = walk_recording([(40.0, 110.0, 0.65)])
    with pytest.raises(KinetrackError, match="cm instead of m"):
        SessionSettings(height_m=170.0)
    rows = []
    s = Session("modern-imu", SessionSettings(height_m=1.60, startup=False, settle_s=0.0, emit_every_s=5.0))
    for i in range(0, len(t), 2000):
        out = s.feed_samples(t[i : i + 2000], acc[i : i + 2000], gyr[i : i + 2000])
        rows.append(out.activity)
    rows.append(s.finish().activity)
    bouts = [p.bouts for p in rows if p is not None and len(p.bouts["start_s"])]
    assert bouts, "no walking bout reached the session's output"
    length = np.concatenate([b["pendulum_length_m"] for b in bouts])
    np.testing.assert_allclose(length, gait.SENSOR_HEIGHT_PER_BODY_HEIGHT * 1.60)
    assert np.concatenate([b["pendulum_length_assumed"] for b in bouts]).all()
