"""Position on the shared reference trials, at the level measured when the methods were fixed
(docs/position.md): regression guards against real data, and the baseline's divergence."""

from __future__ import annotations

import pytest

from kinetrack.bench import position as bp
from kinetrack.io.reference_trial import read_reference_trial

pytestmark = pytest.mark.slow


def _metrics(data_root, name, method):
    trial = read_reference_trial(data_root / "reference-trials" / f"{name}.h5")
    return {k: v for k, v, _ in bp.metrics(trial, bp.METHODS[method](trial, {}))}


@pytest.mark.parametrize("side", ["left", "right"])
def test_foot_zupt_on_the_gaitmap_example(data_root, side):
    m = _metrics(data_root, f"gaitmap-example__{side}", "kinetrack-zupt")
    base = _metrics(data_root, f"gaitmap-example__{side}", "thesis-double-integration")
    assert m["stride_length_mae_m"] < 0.055 and m["ate_rmse_m"] < 0.30
    assert base["ate_rmse_m"] > 10 * m["ate_rmse_m"]


@pytest.mark.parametrize("side", ["left", "right"])
def test_foot_stride_wise_default_on_the_gaitmap_example(data_root, side):
    # Measured 1.6 / 1.4 cm and 0.18 / 0.21 m when fixed; gaitmap's RtsKalman 4.2 cm.
    m = _metrics(data_root, f"gaitmap-example__{side}", "kinetrack-zupt-stride")
    assert m["stride_length_mae_m"] < 0.025 and m["ate_rmse_m"] < 0.25


def test_foot_stride_wise_default_closes_the_xio_loop(data_root):
    # Measured 0.035 m when fixed.
    m = _metrics(data_root, "xio-gait-tracking__short_walk", "kinetrack-zupt-stride")
    assert m["loop_closure_m"] < 0.06


def test_foot_stride_wise_default_holds_at_other_rates(data_root):
    # The same parameters on the gaitmap example resampled (anti-aliased) to 60 / 100 / 400 Hz:
    # measured 3.9 / 2.5-2.9 / 1.4-1.6 cm.
    for side in ("left", "right"):
        trial = read_reference_trial(data_root / "reference-trials" / f"gaitmap-example__{side}.h5")
        for rate, bound in ((60.0, 0.05), (100.0, 0.035), (400.0, 0.025)):
            t = bp.resampled(trial, rate)
            m = {k: v for k, v, _ in bp.metrics(t, bp.METHODS["kinetrack-zupt-stride"](t, {}))}
            assert m["stride_length_mae_m"] < bound, (side, rate, m)


def test_foot_zupt_closes_the_xio_loop(data_root):
    m = _metrics(data_root, "xio-gait-tracking__short_walk", "kinetrack-zupt")
    assert m["loop_closure_m"] < 0.10


@pytest.mark.parametrize("trial", ["ha001_test5_trial1", "ms001_test5_trial1"])
def test_trunk_step_and_heading_on_mobilise_d_straight_walks(data_root, trial):
    m = _metrics(data_root, f"mobgap-lab__{trial}", "kinetrack-step-heading")
    base = _metrics(data_root, f"mobgap-lab__{trial}", "thesis-double-integration")
    assert m["stride_length_mae_m"] < 0.16 and m["walking_speed_mae_m_s"] < 0.12
    assert m["stride_length_mae_m"] < base["stride_length_mae_m"]
