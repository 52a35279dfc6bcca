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
    """Default settle_s (epochs settle 75 min later). The fall is inside the first 30 s, the
    window the start-up calibration holds back from the estimator: the fall detector sees the
    samples before it, so the alert is as quick with the start-up as without."""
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
    assert impact_s < STARTUP_SPAN_S  # the case this test is about
    assert fed_to_s - alert.time_s <= 5.0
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


def test_the_analyzer_keeps_its_windows_not_the_recording():
    """Memory is bounded by settle + context + one emission step, however long the stream:
    the live analyzer's posture epochs stop growing once the first rows are emitted."""
    rate_hz, hours = 10.0, 3.0
    settings = SessionSettings(settle_s=600.0, emit_every_s=300.0, context_s=600.0, with_falls=False)
    s = Session("modern-imu", settings)
    rng = np.random.default_rng(0)
    kept = []
    block = int(600 * rate_hz)
    n = int(hours * 3600 * rate_hz)
    for i in range(0, n, block):
        t = np.arange(i, min(n, i + block)) / rate_hz
        acc = np.tile([0.0, 0.0, 9.81], (len(t), 1)) + rng.normal(0, 0.3, (len(t), 3))
        s.feed_samples(t, acc, rng.normal(0, 0.05, (len(t), 3)))
        kept.append(len(s.get_state()["analysis"]["analyzer"].get("posture.index", [])))
    bound_s = settings.settle_s + settings.context_s + settings.emit_every_s + 600.0 + 60.0
    assert max(kept[3:]) <= bound_s, kept  # 1-s posture epochs
    assert kept[-1] <= kept[len(kept) // 2] + 1  # flat, not growing with the stream
    out = s.finish()
    assert out.days and out.days[0]["wear_h"] + out.days[0]["nonwear_h"] > 2.9
