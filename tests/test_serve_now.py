"""The live view's provisional posture and ENMO (`serve.live.now_values`, shown while the
settled epochs are LIVE_SETTLE_S behind): against closed forms — a sensor at rest upright is
standing, flat is lying, ENMO at rest is 0 and for |a| = g + A·sin(ωt) it is A/π."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack.constants import GRAVITY_M_S2
from kinetrack.serve.live import now_values

RATE_HZ = 100.0


def block(seconds: float, acc_dir, amp_m_s2: float = 0.0, freq_hz: float = 2.0):
    t = 1000.0 + np.arange(int(seconds * RATE_HZ)) / RATE_HZ
    mag = GRAVITY_M_S2 + amp_m_s2 * np.sin(2 * np.pi * freq_hz * t)
    d = np.asarray(acc_dir, float) / np.linalg.norm(acc_dir)
    return t, mag[:, None] * d[None, :]


def test_upright_at_rest_is_standing_with_no_enmo():
    t, a = block(1.0, [0, 0, 1])
    v = now_values(t, a, (0.0, 0.0, 1.0))
    assert v["posture_now"] == "standing"
    assert v["enmo_mg_now"] == pytest.approx(0.0, abs=1e-6)


def test_flat_is_lying():
    t, a = block(1.0, [1, 0, 0])
    assert now_values(t, a, (0.0, 0.0, 1.0))["posture_now"] == "lying"


def test_enmo_of_a_sinusoid_is_amplitude_over_pi():
    amp = 2.0
    t, a = block(5.0, [0, 0, 1], amp_m_s2=amp)  # one whole 5-s ENMO epoch (1000..1005 s)
    want_mg = amp / np.pi / GRAVITY_M_S2 * 1000.0
    assert now_values(t, a, (0.0, 0.0, 1.0))["enmo_mg_now"] == pytest.approx(want_mg, rel=0.02)


def test_too_few_samples_give_none():
    t, a = block(0.01, [0, 0, 1])
    assert now_values(t, a, (0.0, 0.0, 1.0)) == {"posture_now": None, "enmo_mg_now": None}
