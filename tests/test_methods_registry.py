"""The estimation registry (`estimate.methods`) drives the streaming estimator: every thesis
variant × orientation source builds a `TrackEstimator` whose outputs are those of the core filter
the entry names, and placement properties come from the placement table."""

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.errors import KinetrackError
from kinetrack.estimate import methods
from kinetrack.estimate.pipeline import TrackEstimator, choose_method, startup_params


def _still(n=400, rate_hz=100.0):
    t = np.arange(n) / rate_hz
    rng = np.random.default_rng(3)
    acc = np.tile([0.3, -0.2, 9.78], (n, 1)) + rng.normal(0, 0.02, (n, 3))
    gyr = np.tile([0.01, -0.02, 0.005], (n, 1)) + rng.normal(0, 0.002, (n, 3))
    return t, acc, gyr


@pytest.mark.parametrize("variant", methods.THESIS_VARIANTS)
@pytest.mark.parametrize("orientation", methods.STREAM_ORIENTATIONS)
def test_each_entry_runs_the_filter_it_names(variant, orientation):
    t, acc, gyr = _still()
    method = choose_method("lower_back", variant, orientation)
    tracks = TrackEstimator(method).run(t, acc, gyr)
    thesis = _core.ThesisFilter(variant).run(t, acc, gyr)
    np.testing.assert_array_equal(tracks.pos_m, thesis["pos_m"])
    if methods.stream_orientation(orientation).make_filter is None:
        assert method["orientation"] == f"thesis-{variant}"
        np.testing.assert_array_equal(tracks.quat, thesis["quat"])
    else:
        assert method["orientation"] == orientation
        np.testing.assert_array_equal(tracks.quat, _core.KinetrackFilter().run(t, acc, gyr)["quat"])


def test_startup_calibration_only_for_variants_that_take_it():
    t, acc, gyr = _still(n=800)
    for name, entry in methods.THESIS_VARIANT_ENTRIES.items():
        extra, report = startup_params(t, acc, gyr, name, {})
        if entry.startup_calibration:
            assert report["at_rest"] and set(extra) == {"initial_gyr_bias_rad_s", "initial_quat"}
            np.testing.assert_allclose(extra["initial_gyr_bias_rad_s"], [0.01, -0.02, 0.005], atol=1e-3)
        else:
            assert (extra, report) == ({}, None)


def test_unknown_labels_and_names_are_named():
    with pytest.raises(KinetrackError, match="unknown position method 'kalman'"):
        TrackEstimator({"position": "kalman", "orientation": "kinetrack"})
    with pytest.raises(KinetrackError, match="unknown orientation method 'vqf'"):
        TrackEstimator({"position": "thesis-fixed", "orientation": "vqf"})
    with pytest.raises(KinetrackError, match="unknown orientation filter"):
        methods.stream_orientation("vqf")


def test_placement_table_says_which_are_wrists():
    from kinetrack.analyse.sleep import is_wrist

    assert [p for p in methods.PLACEMENTS if is_wrist(p)] == ["wrist", "left_wrist", "right_wrist"]
    assert is_wrist("Left_Wrist") and not is_wrist(None) and not is_wrist("wristband")


def test_without_position_the_thesis_filter_does_not_run_and_resume_still_equals_straight():
    t, acc, gyr = _still(n=600)
    full = TrackEstimator(choose_method("lower_back", "fixed", "kinetrack")).run(t, acc, gyr)
    method = choose_method("lower_back", "fixed", "kinetrack", position=False)
    assert method["position"] == methods.NO_POSITION
    whole = TrackEstimator(method).run(t, acc, gyr)
    np.testing.assert_array_equal(whole.quat, full.quat)  # same orientation, bias, rest
    np.testing.assert_array_equal(whole.rest, full.rest)
    assert np.isnan(whole.pos_m).all() and np.isnan(whole.vel_m_s).all()
    first = TrackEstimator(method)
    a = first.run(t[:250], acc[:250], gyr[:250])
    state = first.get_state()
    assert set(state) == {"orientation"}  # nothing of the thesis filter is kept
    second = TrackEstimator(method)
    second.set_state(state)
    b = second.run(t[250:], acc[250:], gyr[250:])
    np.testing.assert_array_equal(np.vstack([a.quat, b.quat]), whole.quat)
    with pytest.raises(KinetrackError, match="needs an orientation filter of its own"):
        choose_method("lower_back", "fixed", "thesis", position=False)
