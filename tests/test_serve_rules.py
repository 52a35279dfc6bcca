"""User rules run live next to the shipped ones (`kinetrack serve --rules module:factory`):
the service's ingest and analysis pool in-process on a real SQLite file, a simulated 100-Hz
walk, and a plug-in rule that alerts on the first walking bout."""

from __future__ import annotations

import hashlib
import time

import pytest

from kinetrack.analyse.rules import Alert, Rule
from kinetrack.bench.serve import imu_stream
from kinetrack.errors import KinetrackError
from kinetrack.serve.config import ServeConfig
from kinetrack.serve.live import load_rules
from kinetrack.serve.service import Service


class FirstBout(Rule):
    name = "first_bout"
    _state_fields = ("seen",)

    def __init__(self) -> None:
        self.seen = False

    def observe(self, obs):
        if obs.kind == "bout" and not self.seen:
            self.seen = True
            return [Alert(self.name, obs.time_s, "info", "first walk of the stream", {})]
        return []


def make() -> list:
    return [FirstBout()]


def test_bad_rule_specs_are_refused_by_name():
    with pytest.raises(KinetrackError, match="no_such_module"):
        load_rules("no_such_module:f")
    with pytest.raises(KinetrackError, match="unique"):
        load_rules("kinetrack.analyse.rules:default_rules")
    assert [r.name for r in load_rules(f"{__name__}:make")][-1] == "first_bout"


@pytest.mark.slow
def test_user_rule_raises_live_alert(tmp_path):
    svc = Service(ServeConfig(tmp_path, rules=f"{__name__}:make"))
    st = svc.storage
    st.create_patient("p1", "P", "UTC", "lower_back", "modern-imu")
    st.create_device("d1", "p1", "", None)
    st.upsert_stream("d1", "s", "p1", 1_700_000_000.0, "modern-imu", "lower_back")
    svc.ingest.start()
    svc.pool.start()
    try:
        raw, _ = imu_stream(200.0, "walking")
        per = 2800
        for k, off in enumerate(range(0, len(raw), per)):
            data = raw[off : off + per]
            svc.ingest.submit("d1", "s", k, off, hashlib.sha256(data).hexdigest(), data, time.monotonic()).result(30)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            alerts = st.list_alerts(["p1"]).items
            if any(a["rule"] == "first_bout" for a in alerts):
                break
            time.sleep(0.2)
        user = [a for a in alerts if a["rule"] == "first_bout"]
        assert len(user) == 1 and user[0]["severity"] == "info"
        assert 1_700_000_000.0 < user[0]["event_time"] < 1_700_000_200.0
    finally:
        svc.pool.stop()
        svc.ingest.stop()
