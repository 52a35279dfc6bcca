"""`ActivityAnalyzer` cuts the stream only where the result cannot depend on the cut: on an
irregular (Axivity-like) clock, any chunking gives the same contacts, steps, turns, bouts and
epochs bit for bit as one call; asking for the rows so far (`result`) in the middle changes
nothing that comes later; `trim` drops exactly the rows before its times."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from kinetrack.analyse.activity import ActivityAnalyzer
from kinetrack.sim.patient import DayPlan, Segment, render_day

TABLES = ("enmo", "posture", "transitions", "bouts", "steps", "turns", "nonwear_blocks")


@cache
def walks() -> tuple[np.ndarray, ...]:
    """20 min: walks of 250 s and 180 s around sitting and standing, 100 Hz, sample times
    from block time stamps rounded to 1/65536 s (intervals vary by a few µs)."""
    segs, t0 = [], 0.0
    for kind, dur in (("standing", 40.0), ("walking", 250.0), ("sitting", 200.0), ("standing", 30.0)):
        segs.append(
            Segment(t0, dur, kind, cadence_spm=108.0, speed_m_s=1.1) if kind == "walking" else Segment(t0, dur, kind)
        )
        t0 += dur
    for kind, dur in (("walking", 180.0), ("standing", 100.0), ("sitting", 400.0)):
        segs.append(
            Segment(t0, dur, kind, cadence_spm=100.0, speed_m_s=1.0) if kind == "walking" else Segment(t0, dur, kind)
        )
        t0 += dur
    d = render_day(DayPlan(0, segs, 105.0, 1.05), rate_hz=100.0, seed=4)
    n = len(d.time_s)
    k = np.arange(0, n + 80, 80)
    stamps = np.round((k / 100.0 + 2e-4 * np.sin(k)) * 65536) / 65536
    i = np.arange(n)
    t = stamps[i // 80] + (stamps[i // 80 + 1] - stamps[i // 80]) * (i % 80) / 80
    return t, d.acc_m_s2, d.gyr_rad_s, d.quat


def feed(an: ActivityAnalyzer, cuts: list[int], ask_at: tuple[int, ...] = ()) -> ActivityAnalyzer:
    t, a, g, q = walks()
    bounds = [0, *sorted(set(cuts)), len(t)]
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        an.add(t[lo:hi], a[lo:hi], g[lo:hi], q[lo:hi])
        if hi in ask_at:  # every sample before the next one is in
            an.result(until_s=float(t[hi]) if hi < len(t) else np.inf, horizon_s=float(t[hi - 1]) - 30.0)
    return an


def assert_identical(x, y) -> None:
    for name in TABLES:
        a, b = getattr(x, name), getattr(y, name)
        assert sorted(a) == sorted(b), name
        for k in a:
            assert np.asarray(a[k]).tobytes() == np.asarray(b[k]).tobytes(), f"{name}.{k}"
    assert np.asarray(x.ic_time_s).tobytes() == np.asarray(y.ic_time_s).tobytes()


@pytest.mark.parametrize("window_s", [60.0, 600.0])
def test_any_chunking_equals_one_call_bit_for_bit(window_s):
    t = walks()[0]
    one = ActivityAnalyzer(gait_window_s=window_s)
    one.add(*walks())
    want = one.finish()
    assert len(want.bouts["start_s"]) == 2 and len(want.ic_time_s) > 500
    rng = np.random.default_rng(1)
    cuts = [int(c) for c in np.cumsum(rng.integers(50, 9000, 400)) if c < len(t)]
    assert_identical(feed(ActivityAnalyzer(gait_window_s=window_s), cuts).finish(), want)


def test_rows_so_far_change_nothing_later():
    t = walks()[0]
    cuts = list(range(3000, len(t), 3000))
    want = feed(ActivityAnalyzer(gait_window_s=60.0), cuts).finish()
    an = feed(ActivityAnalyzer(gait_window_s=60.0), cuts, ask_at=tuple(cuts[::7]))
    assert_identical(an.finish(), want)
    # The rows so far hold the decided contacts: those of the first walk, once it is over.
    an = feed(ActivityAnalyzer(gait_window_s=60.0), [c for c in cuts if t[c] < 400.0])
    part = an.result(until_s=400.0, horizon_s=350.0)
    first = want.ic_time_s[want.ic_time_s < 300.0]
    np.testing.assert_array_equal(part.ic_time_s[part.ic_time_s < 300.0], first)


def test_trim_drops_exactly_the_rows_before():
    t, a, g, q = walks()
    an = ActivityAnalyzer(gait_window_s=60.0)
    n = int(np.searchsorted(t, 700.0))
    an.add(t[:n], a[:n], g[:n], q[:n])
    full = an.result(until_s=float(t[n]), horizon_s=600.0)
    dropped = an.trim(epochs_from_s=300.0, contacts_from_s=150.0)
    assert dropped == int(np.count_nonzero(full.ic_time_s < 150.0)) > 0
    cut = an.result(until_s=float(t[n]), horizon_s=600.0)
    np.testing.assert_array_equal(cut.ic_time_s, full.ic_time_s[full.ic_time_s >= 150.0])
    assert cut.enmo["start_s"][0] == 300.0 and cut.posture["start_s"][0] == 300.0
    keep = full.steps["step_end_s"] >= 150.0
    np.testing.assert_array_equal(cut.steps["step_length_m"], full.steps["step_length_m"][keep])
