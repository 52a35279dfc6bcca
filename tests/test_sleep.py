"""Sleep: the core's rest-activity rhythm against closed forms, the nights of simulated days
against the simulator's bedtime / wake truth (trunk sensor, lying rule), and HDCZA on a
synthetic wrist signal whose still night is known."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.analyse import sleep

DAY_S = 86400.0


def test_rhythm_closed_forms():
    # Two days, hourly: 10 mg from 00 to 06, 50 mg otherwise -> IS = 1, L5 = 10, M10 = 50.
    x = np.array([10.0 if h % 24 < 6 else 50.0 for h in range(48)])
    r = sleep.rest_activity(x)
    assert r["IS"] == pytest.approx(1.0)
    assert r["L5_mg"] == pytest.approx(10.0) and r["M10_mg"] == pytest.approx(50.0)
    assert r["RA"] == pytest.approx(40.0 / 60.0)
    assert 0.0 <= r["L5_start_h"] <= 1.0
    # IV closed form: 3 jumps of 40 over 47 pairs; variance sum 48 · 40² · (1/4)(3/4).
    iv = 48 * 3 * 40.0**2 / (47 * 48 * 40.0**2 * 3 / 16)
    assert r["IV"] == pytest.approx(iv)
    # Alternating hours: IV = n Σd² / ((n−1) Σ(x−x̄)²) = 48·47·4 / (47·48) = 4 → ~2 (white noise is 2).
    alt = np.array([0.0, 2.0] * 24)
    assert sleep.rest_activity(alt)["IV"] == pytest.approx(4.0)
    # A night over midnight (22–03 quiet): the circular profile finds L5 at 22 h.
    y = np.array([5.0 if (h % 24 >= 22 or h % 24 < 3) else 40.0 for h in range(72)])
    assert sleep.rest_activity(y)["L5_start_h"] == pytest.approx(22.0)
    # Random days against a numpy oracle of IS.
    rng = np.random.default_rng(0)
    z = rng.gamma(2.0, 10.0, 24 * 5)
    prof = z.reshape(5, 24).mean(0)
    is_ref = len(z) * np.sum((prof - z.mean()) ** 2) / (24 * np.sum((z - z.mean()) ** 2))
    assert sleep.rest_activity(z)["IS"] == pytest.approx(is_ref)
    assert np.isnan(sleep.rest_activity(z[:30])["IS"])  # under two days: no figure, no error


@pytest.mark.slow
def test_simulated_nights_bedtime_and_wake_within_10_min():
    from kinetrack.analyse.activity import analyse_arrays
    from kinetrack.sim.patient import plan_days, render_day

    plans = plan_days(3, seed=5)
    ds = [render_day(p, rate_hz=10.0, seed=5) for p in plans]
    cat = lambda k: np.concatenate([getattr(d, k) for d in ds])  # noqa: E731
    t, a, g, q = cat("time_s"), cat("acc_m_s2"), cat("gyr_rad_s"), cat("quat")
    r = analyse_arrays(t, a, g, q)
    windows = [(DAY_S / 2 + k * DAY_S, DAY_S / 2 + (k + 1) * DAY_S) for k in range(-1, 3)]
    nights = [n for n in sleep.nights(t, a, windows, posture=r.posture) if n["complete"]]
    assert len(nights) == 2  # two whole nights; the first and the last are cut by the data
    for n in nights:
        d = n["window"] - 1  # window k runs from noon of day k - 1
        bed_true = d * DAY_S + plans[d].truth()["bedtime_s"]
        wake_true = (d + 1) * DAY_S + plans[d + 1].truth()["wake_s"]
        assert abs(n["bedtime_s"] - bed_true) < 600.0
        assert abs(n["wake_s"] - wake_true) < 600.0
        assert n["time_in_bed_s"] == pytest.approx(n["wake_s"] - n["bedtime_s"])
        assert 0.9 < n["efficiency"] <= 1.0  # the simulated sleeper stays in bed, fidgeting
        assert n["waso_s"] >= 0 and n["awakenings"] >= 0


def _wrist(bed_h: float, wake_h: float, rate_hz: float = 5.0, seed: int = 0):
    """A day of a wrist: awake the arm moves (angle-z wanders tens of degrees per minute);
    asleep it lies still but for a turn every ~40 min."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 36 * 3600.0, 1.0 / rate_hz)  # from noon
    h = 12.0 + t / 3600.0
    asleep = (h >= bed_h) & (h < wake_h)
    step = np.where(asleep, 0.0, rng.normal(0.0, 4.0, len(t)))
    turns = asleep & (rng.uniform(size=len(t)) < 1.0 / (2400 * rate_hz))
    step[turns] = rng.normal(0.0, 30.0, int(turns.sum()))
    ang = np.deg2rad(60.0 * np.sin(np.deg2rad(np.cumsum(step))))
    acc = 9.81 * np.column_stack([np.cos(ang), np.zeros_like(ang), np.sin(ang)])
    acc += rng.normal(0.0, 0.01, acc.shape)
    return t, acc


def test_hdcza_finds_the_still_night_of_a_wrist():
    t, acc = _wrist(23.0, 31.0)  # 23:00 to 07:00
    n = sleep.nights(t, acc, [(0.0, DAY_S)], placement="wrist")
    assert len(n) == 1
    assert abs(n[0]["bedtime_s"] - 11 * 3600.0) < 600.0
    assert abs(n[0]["wake_s"] - 19 * 3600.0) < 600.0
    assert 0.13 <= n[0]["threshold_deg"] <= 0.5
    assert n[0]["awakenings"] >= 1  # the turns interrupt sustained inactivity


def test_bad_input_is_refused_clearly():
    from kinetrack.errors import KinetrackError

    with pytest.raises(KinetrackError, match="posture"):
        sleep.nights(np.arange(10.0), np.zeros((10, 3)), [(0.0, 10.0)])
    with pytest.raises(ValueError, match="must not decrease"):
        _core.sleep_epoch_angles(np.array([1.0, 0.0]), np.zeros((2, 3)), 0.0, 5.0, 1)
    with pytest.raises(ValueError, match="SleepParams"):
        _core.sleep_nights(np.zeros(4), [(0, 4)], lying=np.zeros(4), min_block_s=-1.0)


def test_sleep_epochs_chunked_and_resumed_equal_one_call():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.02, 0.06, 20000))
    acc = rng.normal(0.0, 1.0, (len(t), 3)) + np.array([0.0, 0.0, 9.81])
    whole = sleep.sleep_epochs(t, acc)
    s = sleep.SleepEpochs()
    cuts = np.sort(rng.choice(len(t), 12, replace=False))
    parts = np.split(np.arange(len(t)), cuts)
    for i, idx in enumerate(parts):
        s.add(t[idx], acc[idx])
        if i == 5:  # save and resume mid-way, through plain arrays
            state = {k: np.array(v) for k, v in s.get_state().items()}
            s = sleep.SleepEpochs()
            s.set_state(state)
    got = s.finish()
    for k in ("index", "angle_z_deg", "gravity"):
        np.testing.assert_array_equal(got[k], whole[k])
    assert len(whole["index"]) == int(t[-1] // 5.0) - int(t[0] // 5.0) + 1


def test_waso_and_awakenings_closed_form():
    # 8 h in bed on 5-s epochs; two restless spells (posture changes of 10° every epoch) of
    # 10 and 3 min in the middle: WASO = 13 min, 2 awakenings, latency one epoch (the first
    # epoch has no previous one to be still against).
    n = 8 * 720
    theta = np.zeros(n)
    for a, m in ((2000, 120), (4000, 36)):
        theta[a : a + m] = np.where(np.arange(m) % 2 == 0, 10.0, 0.0)
    g = np.column_stack([np.sin(np.deg2rad(theta)), np.zeros(n), np.cos(np.deg2rad(theta))])
    lying = np.ones(n)
    (night,) = _core.sleep_nights(np.zeros(n), [(0, n)], gravity=g, lying=lying)
    assert night["time_in_bed_s"] == 8 * 3600.0
    assert night["waso_s"] == pytest.approx(13 * 60.0)
    assert night["awakenings"] == 2
    assert night["sleep_latency_s"] == 5.0
    assert night["total_sleep_s"] == pytest.approx(8 * 3600.0 - 13 * 60.0 - 5.0)
    assert night["efficiency"] == pytest.approx(night["total_sleep_s"] / night["time_in_bed_s"])
    # Still for 2.5 min (under the 5-min rule) between two moves is not sleep: the first
    # spell grows by the still gap and the second move (30 + 10 epochs), still 2 awakenings.
    theta2 = theta.copy()
    theta2[2150:2160] = np.where(np.arange(10) % 2 == 0, 10.0, 0.0)
    g2 = np.column_stack([np.sin(np.deg2rad(theta2)), np.zeros(n), np.cos(np.deg2rad(theta2))])
    (n2,) = _core.sleep_nights(np.zeros(n), [(0, n)], gravity=g2, lying=lying)
    assert n2["waso_s"] == pytest.approx((160 + 36) * 5.0) and n2["awakenings"] == 2
