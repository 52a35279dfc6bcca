"""A session run live: the fall alert comes out seconds after the fall (not when the epochs
around it are settled), the observations stay time-ordered, and a session with no analysis
gives orientation at once (the recorder's live view)."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack.estimate.pipeline import STARTUP_SPAN_S
from kinetrack.session import Session, SessionSettings
from kinetrack.source.emulator import simulate_emission


@pytest.mark.parametrize("startup", [False, True])
def test_fall_alert_within_seconds_of_the_fall(startup):
    """Default settle_s (epochs settle 75 min later); the start-up calibration holds the
    first 30 s back, so with it the alert waits for that window to fill."""
    em, stream = simulate_emission("fall", "modern-imu", 1, None)
    data = em.encode()
    per_s = int(round(28 / np.median(np.diff(em.send_s))))  # bytes per second of stream
    s = Session("modern-imu", SessionSettings(startup=startup))
    impact_s = next(e["time_s"] for e in stream.events if e["type"] == "impact")  # simulator truth
    alert_call = None
    for k, i in enumerate(range(0, len(data), per_s)):
        out = s.feed_bytes(data[i : i + per_s])
        if any(a.rule == "fall" for a in out.alerts):
            alert_call = k
            alert = next(a for a in out.alerts if a.rule == "fall")
            fed_to_s = out.qc["last_time_s"]
            break
    assert alert_call is not None, "no fall alert before the end of the stream"
    # The alert names the impact (device time ≈ true time: the µs clock is 20 ppm off) and
    # comes at most 5 s of stream after it; the settled epochs would take settle_s (75 min).
    assert abs(alert.time_s - impact_s) < 0.5
    held_s = STARTUP_SPAN_S if startup else 0.0
    assert fed_to_s - max(alert.time_s, held_s + float(stream.time_s[0])) <= 5.0
    end = s.finish()
    assert [a.rule for a in end.alerts].count("fall") == 0  # raised once


def test_estimate_only_session_gives_orientation_at_once():
    n = 60
    t = np.arange(n) * 0.01
    acc = np.tile([0.0, 9.81, 0.0], (n, 1))  # the sensor's y axis up
    s = Session(
        "modern-imu",
        SessionSettings(orientation="thesis", startup=False, analyse=False, with_falls=False, rules=[]),
    )
    out = s.feed_samples(t, acc, np.zeros((n, 3)))
    assert out.samples is not None and len(out.samples) == n
    # Earth's down seen from the sensor points along −y once the filter has levelled.
    assert out.samples.down_sensor[-1] @ np.array([0.0, -1.0, 0.0]) > 0.9
    assert out.observations == [] and out.alerts == []
