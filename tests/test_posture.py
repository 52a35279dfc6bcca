"""Posture and transitions against the simulator's sit-stand-lie scenario and patient days."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.sim import scenario, thesis_device

NAMES = ["lying", "sitting", "standing", "upright_moving", "transition"]


@pytest.fixture(scope="module")
def ssl():
    m = scenario("sit-stand-lie", seed=0)
    return m.time_s[::10], m.acc_m_s2[::10], m.labels[::10]


def _epoch_truth(t, labels, index):
    return labels[np.clip(np.searchsorted(t, index + 0.5), 0, len(t) - 1)]


@pytest.mark.parametrize("thesis", [False, True])
def test_every_held_posture_epoch_is_right(ssl, thesis):
    t, a, lab = ssl
    if thesis:
        t2, a, _, idx = thesis_device.reduce(t, a, np.zeros_like(a), seed=3)
        lab, t = lab[idx], t2
    e = _core.classify_posture(t, a)
    smoothed, tr = _core.postural_transitions(e["index"], e["posture"])
    truth = _epoch_truth(t, lab, e["index"])
    held = truth != "transition"
    got = np.array([NAMES[p] for p in smoothed])
    # The epoch a transition starts or ends in may go either way: allow 1 per transition.
    wrong = np.count_nonzero(got[held] != truth[held])
    assert wrong <= 2 * 6
    # stand→sit, sit→lie, lie→sit, sit→stand (turning over while lying is no transition).
    pairs = list(zip(tr["from"], tr["to"]))
    assert pairs == [(2, 1), (1, 0), (0, 1), (1, 2)]


def test_upright_axis_follows_the_mounting():
    # A sensor mounted with its x axis up reads standing only with upright_axis = x.
    t = np.arange(500) * 0.02
    a = np.tile([9.81, 0.0, 0.0], (500, 1))
    assert set(_core.classify_posture(t, a)["posture"]) == {0}
    assert set(_core.classify_posture(t, a, upright_axis=[1.0, 0.0, 0.0])["posture"]) == {2}


def test_bad_input():
    with pytest.raises(_core.CoreError, match="sitting_deg"):
        _core.classify_posture([0.0], [[0, 0, 9.8]], sitting_deg=80.0)
    with pytest.raises(_core.CoreError, match="one row per sample"):
        _core.classify_posture([0.0, 1.0], [[0, 0, 9.8]])
    with pytest.raises(_core.CoreError, match="known codes"):
        _core.postural_transitions([0, 1], [0, 7])


def test_refine_transitions_refuses_codes_outside_the_stable_postures():
    # Sitting (inclination 60°) then standing (5°) on a 0.25-s grid; the coarse transition
    # 10–12 s is refined to the first fine epoch more than 2° from sitting (10.75 s) and the
    # one from which it stays within 2° of standing (11.5 s).
    start = np.arange(0.0, 30.0, 0.25)
    incl = np.interp(start, [0.0, 10.5, 11.5, 30.0], [60.0, 60.0, 5.0, 5.0])
    tr = {"start_s": np.array([10.0]), "end_s": np.array([12.0]), "from": np.array([1]), "to": np.array([2])}
    r = _core.refine_transitions(start, incl, 0.25, tr)
    assert (r["start_s"][0], r["end_s"][0], r["from"][0], r["to"][0]) == (10.75, 11.5, 1, 2)
    for key, code in (("to", 4), ("from", 256), ("to", -1), ("from", 3)):
        bad = {**tr, key: np.array([code])}
        with pytest.raises(
            _core.CoreError, match=rf"transitions\['{key}'\]\[0\] is {code}; a transition joins stable postures"
        ):
            _core.refine_transitions(start, incl, 0.25, bad)
    with pytest.raises(_core.CoreError, match="transition 0 runs from"):
        _core.refine_transitions(start, incl, 0.25, {**tr, "end_s": np.array([np.nan])})


def test_sit_to_stand_duration_below_the_epoch():
    """Sit-to-stand transitions of the simulated patient day (1.6–3.0 s, the trunk flexing
    forward first) are timed on the 0.25-s inclination grid, not the 1-s posture epochs."""
    from kinetrack.analyse.activity import analyse_arrays
    from kinetrack.estimate.orientation import estimate_orientation

    m = scenario("patient-day", seed=1, day_fraction=0.01, rate_hz=100.0)
    rng = np.random.default_rng(1)
    t, a, g = (
        m.time_s,
        m.acc_m_s2 + rng.normal(0, 0.02, m.acc_m_s2.shape),
        m.gyr_rad_s + rng.normal(0, 0.003, m.gyr_rad_s.shape),
    )
    r = analyse_arrays(t, a, g, estimate_orientation(t, a, g)["quat"])
    tr = r.transitions
    err, durations = [], []
    for e in (e for e in m.events if e["type"] == "sit_to_stand"):
        k = np.flatnonzero((tr["from"] == 1) & (tr["to"] == 2) & (np.abs(tr["start_s"] - e["time_s"]) < 3.0))
        if len(k):
            d = tr["end_s"][k[0]] - tr["start_s"][k[0]]
            durations.append(d)
            err.append(d - e["duration_s"])
    err = np.asarray(err)
    assert len(err) >= 4
    assert any(d % 1.0 for d in durations) and all(d % 0.25 == 0.0 for d in durations)  # the fine grid
    # The band (2° from either posture) trims the slow start and end of the movement: measured
    # durations are a few tenths of a second short, never by a whole epoch.
    assert np.all(np.abs(err) < 1.0) and -0.7 < err.mean() < 0.0 and err.std() < 0.4
