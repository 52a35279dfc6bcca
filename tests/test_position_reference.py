"""Position on the shared reference trials, at the level measured when the methods were fixed
(docs/position.md): regression guards against real data, and the baseline's divergence."""

from __future__ import annotations

import numpy as np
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


def test_foot_zupt_closes_the_xio_loop(data_root):
    m = _metrics(data_root, "xio-gait-tracking__short_walk", "kinetrack-zupt")
    assert m["loop_closure_m"] < 0.10


@pytest.mark.parametrize("trial", ["ha001_test5_trial1", "ms001_test5_trial1"])
def test_trunk_step_and_heading_on_mobilise_d_straight_walks(data_root, trial):
    m = _metrics(data_root, f"mobgap-lab__{trial}", "kinetrack-step-heading")
    base = _metrics(data_root, f"mobgap-lab__{trial}", "thesis-double-integration")
    assert m["stride_length_mae_m"] < 0.16 and m["walking_speed_mae_m_s"] < 0.12
    assert m["stride_length_mae_m"] < base["stride_length_mae_m"]
