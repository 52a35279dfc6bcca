"""The kinetrack filter and smoother on the shared BROAD trials, side by side with VQF
(measured in the same run, one parameter set for all trials)."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.bench.orientation import BROAD_LATENCY_S, rmse_deg
from kinetrack.io import broad
from kinetrack.paths import data_dir

pytestmark = pytest.mark.slow


def _trials():
    d = data_dir() / "broad"
    if not d.is_dir():
        pytest.skip(f"no BROAD data in {d}")
    return [broad.read_trial(f) for f in broad.trial_files(d)]


def _incl(q, trial):
    return rmse_deg(_core.orientation_errors(q, trial.quat_ref)["inclination_rad"], trial.movement)


@pytest.fixture(scope="module")
def results():
    vqf = pytest.importorskip("vqf")
    out = {k: [] for k in ("kt", "kt_lat", "sm", "sm_lat", "vqf", "vqf_lat", "vqf_off")}
    for tr in _trials():
        args = (tr.time_s, tr.acc_m_s2, tr.gyr_rad_s)
        out["kt"].append(_incl(_core.KinetrackFilter().run(*args)["quat"], tr))
        out["kt_lat"].append(_incl(_core.KinetrackFilter(latency_s=BROAD_LATENCY_S).run(*args)["quat"], tr))
        out["sm"].append(_incl(_core.smooth_orientation(*args)["quat"], tr))
        out["sm_lat"].append(_incl(_core.smooth_orientation(*args, latency_s=BROAD_LATENCY_S)["quat"], tr))
        ts = 1.0 / tr.sampling_rate_hz
        v = vqf.VQF(ts).updateBatch(tr.gyr_rad_s, tr.acc_m_s2)
        out["vqf"].append(_incl(v["quat6D"], tr))
        adv = _core.quat_advance(v["quat6D"], tr.gyr_rad_s - v["bias"], BROAD_LATENCY_S)
        out["vqf_lat"].append(_incl(adv, tr))
        out["vqf_off"].append(_incl(vqf.offlineVQF(tr.gyr_rad_s, tr.acc_m_s2, None, ts)["quat6D"], tr))
    return {k: np.array(v) for k, v in out.items()}


def test_causal_filter_level(results):
    # Measured: 0.662° mean (VQF 0.683°), worst trial 1.207° (VQF 1.250°).
    assert results["kt"].mean() <= 0.68
    assert results["kt"].mean() < results["vqf"].mean()
    assert results["kt"].max() <= results["vqf"].max()


def test_smoother_level(results):
    # Measured: 0.541° mean (offline VQF 0.535°); it must beat the causal filter clearly.
    assert results["sm"].mean() <= 0.56
    assert results["sm"].mean() <= 0.85 * results["kt"].mean()


def test_latency_compensation_level(results):
    # Measured with the 2.6 ms BROAD latency: 0.447° causal (VQF, same compensation, 0.487°),
    # 0.292° smoothed.
    assert results["kt_lat"].mean() <= 0.46
    assert results["kt_lat"].mean() < results["vqf_lat"].mean()
    assert results["sm_lat"].mean() <= 0.31
