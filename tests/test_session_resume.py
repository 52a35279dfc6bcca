"""A session saved to bytes at any cut point of the byte stream — mid-frame, mid-epoch, across
a local midnight, between emissions — and restored into a new Session gives exactly the outputs
of one straight run (samples, observations, alerts, days, QC), for every wire format of the
registry (thesis22, imu28, wt901). The streams are the simulator's fall scenario encoded by
the emulator's encoders."""

from __future__ import annotations

import json
from datetime import datetime, timezone
from functools import cache

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kinetrack.session import Session, SessionOutput, SessionSettings, dump_state, load_state
from kinetrack.source.emulator import simulate_emission

DEVICES = {"thesis22": "thesis-nelson2005", "imu28": "modern-imu", "wt901": "witmotion-wt901"}
# Short windows, so a 35-s stream crosses several emissions; device time 0 is 10 s before the
# patient's midnight, so a day ends inside the stream.
SETTINGS = SessionSettings(
    placement="lower_back",
    settle_s=6.0,
    emit_every_s=4.0,
    context_s=8.0,
    tz="Europe/Berlin",
    start_utc=datetime(2026, 3, 1, 22, 59, 50, tzinfo=timezone.utc),
)


@cache
def stream_bytes(wire: str, duration_s: float | None = None) -> bytes:
    em, _ = simulate_emission("fall", DEVICES[wire], 3, duration_s)
    assert em.wire_format == wire
    return em.encode()


def _plain(x):
    return json.loads(json.dumps(x, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


def summary(out: SessionOutput) -> dict:
    """The outputs as comparable plain data (NaN compares equal as text)."""
    s = out.samples
    return {
        "samples": None if s is None else [a.tobytes() for a in (s.time_s, s.acc_m_s2, s.gyr_rad_s, s.quat)],
        "observations": json.dumps(_plain([(o.kind, o.time_s, o.data) for o in out.observations])),
        "alerts": json.dumps(_plain([a.to_dict() for a in out.alerts])),
        "days": json.dumps(_plain(out.days)),
        "qc": json.dumps(_plain(out.qc)),
        "sleep": None
        if out.sleep is None
        else [np.asarray(out.sleep[k]).tobytes() for k in ("index", "angle_z_deg", "gravity")],
    }


def straight(wire: str, settings: SessionSettings = SETTINGS) -> dict:
    s = Session(DEVICES[wire], settings)
    return summary(SessionOutput.merge([s.feed_bytes(stream_bytes(wire)), s.finish()]))


_REFERENCE: dict[str, dict] = {}


def reference(wire: str) -> dict:
    if wire not in _REFERENCE:
        _REFERENCE[wire] = straight(wire)
    return _REFERENCE[wire]


def run_with_cuts(wire: str, cuts: list[int], chunk: int, settings: SessionSettings = SETTINGS) -> dict:
    data = stream_bytes(wire)
    s = Session(DEVICES[wire], settings)
    outs, pos = [], 0
    for cut in sorted(cuts) + [len(data)]:
        while pos < cut:
            end = min(cut, pos + chunk)
            outs.append(s.feed_bytes(data[pos:end]))
            pos = end
        if cut < len(data):
            s = Session.from_state(load_state(dump_state(s.get_state())))
    outs.append(s.finish())
    return summary(SessionOutput.merge(outs))


def test_straight_run_sees_the_fall_and_the_midnight():
    for wire in DEVICES:
        ref = reference(wire)
        alerts = json.loads(ref["alerts"])
        assert [a["rule"] for a in alerts][:1] == ["fall"], alerts
        days = json.loads(ref["days"])
        assert [d["day"] for d in days] == [0, 1]  # 10 s before midnight, then the next day
        obs = json.loads(ref["observations"])
        assert [o[1] for o in obs] == sorted(o[1] for o in obs)  # time-ordered


def test_streamed_sleep_epochs_equal_one_call_over_the_samples():
    """The session's sleep epochs, handed out block by block, are those of
    `analyse.sleep.sleep_epochs` over all its calibrated samples at once."""
    from kinetrack.analyse.sleep import sleep_epochs

    data = stream_bytes("imu28")
    s = Session(DEVICES["imu28"], SETTINGS)
    outs = [s.feed_bytes(data[i : i + 700]) for i in range(0, len(data), 700)]
    kept = s.get_state()["sleep"]  # only the open epoch's samples, not the epochs handed out
    assert len(kept["index"]) == 0 and 0 < len(kept["tail_t"]) and np.ptp(kept["tail_t"]) < 5.0
    out = SessionOutput.merge([*outs, s.finish()])
    one = sleep_epochs(out.samples.time_s, out.samples.acc_m_s2)
    assert len(one["index"]) >= 6  # a 35-s stream: 5-s epochs
    for k in ("index", "angle_z_deg", "gravity"):
        np.testing.assert_array_equal(out.sleep[k], one[k])


@pytest.mark.parametrize("wire", sorted(DEVICES))
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_resume_at_random_cuts_equals_one_run(wire, data):
    n = len(stream_bytes(wire))
    cuts = data.draw(st.lists(st.integers(1, n - 1), min_size=1, max_size=3))
    chunk = data.draw(st.sampled_from([61, 333, 4096, n]))
    assert run_with_cuts(wire, cuts, chunk) == reference(wire)


BATCHED = SessionSettings(**{**SETTINGS.__dict__, "batch_s": 3.0})


@pytest.mark.parametrize("wire", sorted(DEVICES))
def test_batched_session_resumes_and_equals_the_unbatched(wire):
    """Gathering samples before estimation (batch_s) changes when outputs come, not what."""
    ref = reference(wire)
    n = len(stream_bytes(wire))
    assert straight(wire, BATCHED) == ref
    assert run_with_cuts(wire, [n // 3 + 1, 2 * n // 3 + 5], 500, BATCHED) == ref


def test_cut_mid_frame_and_mid_epoch_explicitly():
    wire = "thesis22"
    frame = 22
    n = len(stream_bytes(wire))
    # A byte inside a frame, at 2.5 s (mid ENMO epoch), and just after an emission.
    cuts = [frame * 10 + 5, int(n * 2.5 / 35) + 3, int(n * 0.5) + 11]
    assert run_with_cuts(wire, cuts, 1000) == reference(wire)


def test_state_is_plain_data_and_refuses_garbage():
    s = Session("modern-imu", SETTINGS)
    s.feed_bytes(stream_bytes("imu28")[:5000])
    state = s.get_state()

    def walk(x):
        if isinstance(x, dict):
            for k, v in x.items():
                assert isinstance(k, str)
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)
        else:
            assert x is None or isinstance(x, (bool, int, float, str, np.ndarray)), type(x)

    walk(state)
    from kinetrack.errors import KinetrackError

    with pytest.raises(KinetrackError):
        load_state(b"not a state")
    with pytest.raises(KinetrackError):
        Session.from_state({"format": "something else"})


@pytest.mark.slow
@pytest.mark.parametrize("wire", sorted(DEVICES))
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_resume_at_many_random_cuts_slow(wire, data):
    n = len(stream_bytes(wire))
    cuts = data.draw(st.lists(st.integers(1, n - 1), min_size=1, max_size=8))
    chunk = data.draw(st.integers(97, 5000))
    assert run_with_cuts(wire, cuts, chunk) == reference(wire)
