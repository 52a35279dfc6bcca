"""The web app's own endpoints (serve/web_api.py) and page routes on a real `kinetrack serve`
process: today's hourly activity against the seeded epochs, trends against the injected decline
and the core change detector, per-patient access and audit, the pages' security headers, and
the vendored assets (with their licences) served from the package."""

from __future__ import annotations

import re

import numpy as np
import pytest

from kinetrack.bench.webapp_sim import add_patient, add_user, seed_history, start_server

pytestmark = pytest.mark.slow
DECLINE_DAY = 28


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    s = start_server(tmp_path_factory.mktemp("webapp-api"))
    try:
        add_user(s, "dr_a")
        add_user(s, "dr_b")
        add_patient(s, "p1", "Ann Example", "Europe/Zurich", ("dr_a",))
        add_patient(s, "p2", "Bob", "Asia/Tokyo", ("dr_b",))
        s.truth = seed_history(s, "p1", "Europe/Zurich", n_days=42, decline_start_day=DECLINE_DAY)
        yield s
    finally:
        s.stop()


def _seeded_today(srv):
    """Today's seeded ENMO epochs of p1, read back from the database as stored."""
    from kinetrack.serve.storage import open_storage

    st = open_storage(f"sqlite:///{srv.data_dir / 'd' / 'kinetrack.db'}")
    out, cursor = [], None
    while True:
        page = st.list_epochs("p1", "enmo_epoch", None, None, cursor, 1000)
        out += page.items
        cursor = page.next_cursor
        if cursor is None:
            break
    st.engine.dispose()
    return out


def test_today_hourly_activity_matches_the_stored_epochs(srv):
    body = srv.login("dr_a").ok("GET", "/web/today")
    (row,) = body["items"]  # dr_a sees p1 only
    assert row["patient_id"] == "p1"
    epochs = _seeded_today(srv)
    t = np.array([e["time_utc"] for e in epochs])
    v = np.array([e["data"]["enmo_mg"] for e in epochs])
    hour = np.floor((t - row["day_start"]) / 3600.0).astype(int)
    for h, got in enumerate(row["enmo_hourly_mg"]):
        sel = hour == h
        if sel.any():
            assert got == pytest.approx(v[sel].mean(), rel=1e-9)
        else:
            assert got is None
    assert row["wear_s"] == pytest.approx(5.0 * len(epochs))
    assert len(row["enmo_hourly_mg"]) in (23, 24, 25)


def test_trends_flag_the_injected_decline_with_the_core_detector(srv):
    from kinetrack import _core

    body = srv.login("dr_a").ok("GET", "/patients/p1/trends")
    speed = next(m for m in body["metrics"] if m["name"] == "walking_speed")
    truth = np.array([d["gait_speed_m_s"] for d in srv.truth])
    np.testing.assert_allclose(speed["values"], truth)
    assert speed["days"] == [d["day"] for d in srv.truth]
    # Same decisions and baseline as the core's detector run on the daily truth.
    det = _core.ChangeDetector(direction=-1)
    want = det.run(truth)
    assert speed["alarm"] == [bool(a) for a in want["alarm"]]
    state = det.get_state()
    assert speed["location"] == pytest.approx(state["location"])
    assert speed["band_high"] - speed["band_low"] == pytest.approx(4 * state["scale"])
    first = speed["alarm"].index(True)
    assert DECLINE_DAY <= first < len(truth)
    upright = next(m for m in body["metrics"] if m["name"] == "upright_h")
    want_up = [d["standing_h"] + d["walking_min"] / 60.0 for d in srv.truth]
    np.testing.assert_allclose(upright["values"], want_up)


def test_another_clinicians_patient_does_not_exist_and_reads_are_audited(srv):
    b = srv.login("dr_b")
    assert b.call("GET", "/patients/p1/trends")[0] == 404
    assert b.call("GET", "/patients/nope/trends")[0] == 404
    assert [r["patient_id"] for r in b.ok("GET", "/web/today")["items"]] == ["p2"]
    assert srv.admin.call("GET", "/web/today")[0] == 200
    assert srv.login("dr_a").call("GET", "/patients/p1/trends")[0] == 200
    audit = srv.admin.ok("GET", "/audit?patient_id=p1&limit=1000")["items"]
    assert any(a["action"] == "patient.trends" and a["actor"] == "user:dr_a" for a in audit)
    from kinetrack.bench.webapp_sim import Api

    assert Api(srv.port).call("GET", "/web/today")[0] == 401
    assert Api(srv.port).call("GET", "/patients/p1/trends")[0] == 401


def test_pages_are_served_with_a_strict_policy_and_assets_from_the_package(srv):
    import http.client

    from kinetrack.serve.web import PAGES, STATIC_DIR

    c = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=10)
    for path in ("/app/", "/app/login", "/app/patients/p1", "/app/alerts", "/app/admin"):
        c.request("GET", path)
        r = c.getresponse()
        html = r.read().decode()
        assert r.status == 200, path
        csp = r.getheader("Content-Security-Policy")
        assert "default-src 'self'" in csp and "script-src 'self'" in csp and "frame-ancestors 'none'" in csp
        assert "http://" not in html and "https://" not in html  # nothing from another origin
    c.request("GET", "/")
    r = c.getresponse()
    r.read()
    assert r.status == 307 and r.getheader("Location") == "/app/"
    for asset in (
        "vendor/three/three.min.js",
        "vendor/three/LICENSE",
        "vendor/uplot/uPlot.iife.min.js",
        "vendor/uplot/LICENSE",
        "vendor/qrcode/qrcode.min.js",
        "vendor/qrcode/LICENSE",
        "js/live.js",
    ):
        c.request("GET", f"/app/static/{asset}")
        r = c.getresponse()
        body = r.read()
        assert r.status == 200, asset
        assert body == (STATIC_DIR / asset).read_bytes()
    assert set(PAGES.values()) <= {p.name for p in STATIC_DIR.glob("*.html")}
    # Every page's scripts are local files that exist.
    for page in STATIC_DIR.glob("*.html"):
        text = page.read_text()
        for src in re.findall(r'src="(/app/static/[^"]+)"', text):
            assert (STATIC_DIR / src.removeprefix("/app/static/")).is_file(), (page.name, src)
