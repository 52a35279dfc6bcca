"""The leave-one-dataset-out choice of the foot default (`kinetrack.bench.position_cv`): the
aggregation per dataset, the goal ratio, the minimax choice, and one small real run whose
held-out choices are recomputed here from the grid's own figures."""

import numpy as np
import pytest

from kinetrack.bench import position as bp
from kinetrack.bench import position_cv as cv
from kinetrack.io.reference_trial import ReferenceTrial
from kinetrack.sim.foot import foot


def test_dataset_figures_median_p90_and_failures_count_as_infinite():
    rows = [{"ate_rmse_m": a, "stride_length_mae_m": 0.01} for a in (0.1, 0.2, 0.3, 0.4)]
    f = cv.dataset_figures(rows)
    assert f["ate_median_m"] == pytest.approx(0.25)
    assert f["ate_p90_m"] == pytest.approx(np.percentile([0.1, 0.2, 0.3, 0.4], 90))
    assert f["stride_mae_median_m"] == pytest.approx(0.01)
    assert "loop_closure_m" not in f
    # A trial the method failed on (no figures) is an infinite error, not a dropped trial.
    f2 = cv.dataset_figures(rows[:3] + [{}])
    assert f2["ate_p90_m"] == np.inf and f2["ate_median_m"] == pytest.approx(0.25)


def test_goal_ratio_is_the_worst_figure_over_its_goal():
    assert cv.goal_ratio({"ate_median_m": 0.05, "ate_p90_m": 0.4}) == pytest.approx(2.0)
    assert cv.goal_ratio({"loop_closure_m": 0.03}) == pytest.approx(2.0)
    assert cv.goal_ratio({}) == np.inf


def test_choose_minimises_the_worst_dataset_not_the_sum():
    # Point 0 is best on a and b together by sum, point 1 by the worst of the two.
    table = [
        {"a": {"loop_closure_m": 0.015}, "b": {"loop_closure_m": 0.09}, "c": {"loop_closure_m": 0.3}},
        {"a": {"loop_closure_m": 0.05}, "b": {"loop_closure_m": 0.05}, "c": {"loop_closure_m": 0.015}},
    ]
    assert cv.choose(table, ["a", "b"]) == 1
    assert cv.choose(table, ["a"]) == 0


def _sim_trial(dataset: str, seed: int, gait: str) -> ReferenceTrial:
    m = foot(gait=gait, seed=seed, strides=8, turn_every=4, rate_hz=200.0)
    rng = np.random.default_rng(seed)
    gyr = m.gyr_rad_s + rng.normal(0, 0.005, m.gyr_rad_s.shape)
    acc = m.acc_m_s2 + rng.normal(0, 0.05, m.acc_m_s2.shape)
    return ReferenceTrial(
        dataset=dataset,
        trial=f"{gait}{seed}",
        placement="foot",
        side="left",
        sampling_rate_hz=200.0,
        loop_closed=False,
        source="kinetrack.sim.foot",
        licence="",
        time_s=m.time_s,
        gyr_rad_s=gyr,
        acc_m_s2=acc,
        ref={"ref_time_s": m.time_s, "ref_pos_m": m.pos_m},
    )


def test_held_out_choice_is_made_without_the_held_out_dataset():
    trials = [
        _sim_trial("gaitmap-example", 1, "walk"),
        _sim_trial("gaitmap-example", 2, "walk"),
        _sim_trial("pyshoe-vicon", 3, "run"),
        _sim_trial("pyshoe-vicon", 4, "run"),
    ]
    setting = cv.Setting("zupt-stride", "zupt-stride", {"alpha": (0.1, 0.3), "tilt_window_s": (0.5, 3.0)})
    records, summary = cv.evaluate(trials, bp.metrics, [setting])
    e = summary["settings"]["zupt-stride"]
    # Recompute the grid here and check the held-out point of each fold is the training minimax.
    points = setting.points()
    table = []
    for p in points:
        table.append(
            {
                d: cv.dataset_figures(
                    cv.trial_figures(t, "zupt-stride", p, bp.metrics) for t in trials if t.dataset == d
                )
                for d in ("gaitmap-example", "pyshoe-vicon")
            }
        )
    for held, train in (("gaitmap-example", "pyshoe-vicon"), ("pyshoe-vicon", "gaitmap-example")):
        j = int(np.argmin([cv.goal_ratio(t[train]) for t in table]))
        assert e["held_out"][held]["params"] == points[j]
        assert e["held_out"][held]["figures"] == table[j][held]
    assert summary["best"]["setting"] == "zupt-stride"
    # The simulator's walk and run are tracked to centimetres with the chosen point.
    assert e["in_sample"]["figures"]["pyshoe-vicon"]["ate_median_m"] < 0.05
    assert {r["metric"] for r in records} >= {"held_out_ate_median_m", "in_sample_ate_p90_m"}
