"""The clinician web app in a real browser: headless Debian Chromium (Selenium + chromedriver)
against a real `kinetrack serve` process with simulated patients whose gateways upload the
simulator's packets in real time. Checks sign-in, the patient list's states, a simulated fall
reaching the alerts inbox without a reload (acknowledgement stored and audited), the live view's
orientation against the simulator's truth, per-patient access by URL, and no console errors on
any page; saves a screenshot of each page to docs/screenshots/webapp-*.png."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from kinetrack.bench.webapp_browser import Browser, browser_missing
from kinetrack.bench.webapp_sim import (
    PASSWORD,
    SimGateway,
    add_device,
    add_patient,
    add_user,
    seed_history,
    start_server,
    tilt_error_deg,
)

pytestmark = pytest.mark.slow
SHOTS = Path(__file__).resolve().parents[1] / "docs" / "screenshots"
TABLET = (820, 1180)
DECLINE_DAY = 28
# The software WebGL of headless Chromium reports slow paths as console *warnings*; errors count.
ALLOWED_CONSOLE: tuple[str, ...] = ()


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    missing = browser_missing()
    if missing:
        pytest.skip(f"browser tests need headless Chromium: {missing}")
    # Device-health alerts after 20 s without data, so the list has open alerts of several kinds.
    srv = start_server(tmp_path_factory.mktemp("webapp-serve"), extra_args=("--no-data-after", "20"))
    gateways: list[SimGateway] = []
    try:
        add_user(srv, "dr_a", display_name="Dr Ada Alpha")
        add_user(srv, "dr_b", display_name="Dr Ben Beta")
        add_patient(srv, "p1", "Ann Example", "Europe/Zurich", ("dr_a",))
        add_patient(srv, "p2", "Bob Müller", "America/New_York", ("dr_a",))
        add_patient(srv, "p3", "Cara <b>Bold</b> & Co", "Asia/Tokyo", ("dr_b",))
        add_patient(srv, "p4", "Dora Faller", "Europe/London", ("dr_a",))
        add_patient(srv, "p5", "Emil Neverseen", "UTC", ("dr_a",))
        tokens = {pid: add_device(srv, pid, f"d-{pid}") for pid in ("p1", "p2", "p4")}
        # p1 also has six weeks of daily figures (walking speed declining from day 28) and today so far.
        history = seed_history(srv, "p1", "Europe/Zurich", n_days=42, decline_start_day=DECLINE_DAY)
        # p1: rotations about each axis (the live view); p2: 5 s at rest, then silent (offline).
        # (p1's gateway starts in the live-view test: its rotations must not pass while other tests run.)
        live = SimGateway(srv.port, "d-p1", tokens["p1"], "four-rotations", seed=1, chunk_s=0.2)
        short = SimGateway(srv.port, "d-p2", tokens["p2"], "rest", seed=2, scenario_options={"duration_s": 5.0}).start()
        fall = SimGateway(srv.port, "d-p4", tokens["p4"], "fall", seed=3, chunk_s=0.2)
        gateways += [live, short, fall]
        with Browser() as browser:
            yield {"server": srv, "browser": browser, "live": live, "short": short, "fall": fall, "history": history}
    finally:
        for g in gateways:
            g.stop()
        srv.stop()


def sign_in(browser: Browser, srv, username: str, password: str = PASSWORD) -> None:
    from selenium.webdriver.common.by import By

    d = browser.driver
    d.delete_all_cookies()
    d.get(srv.url + "/app/login")
    d.execute_script("sessionStorage.clear()")
    d.find_element(By.ID, "username").send_keys(username)
    d.find_element(By.ID, "password").send_keys(password)
    d.find_element(By.ID, "submit").click()


def wait_for(browser: Browser, script: str, timeout_s: float = 10.0, what: str = ""):
    """Poll a JavaScript expression until it is truthy; returns its value."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = browser.driver.execute_script(f"return ({script});")
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what or script}")
        time.sleep(0.1)


def decode_qr(data_url: str) -> str:
    """The text of the QR code in an image data URL, read by an independent decoder (zxing-cpp)."""
    import base64
    import io

    zxingcpp = pytest.importorskip("zxingcpp", reason="the QR check needs the zxing-cpp package")
    from PIL import Image

    img = Image.open(io.BytesIO(base64.b64decode(data_url.split(",", 1)[1]))).convert("L")
    codes = zxingcpp.read_barcodes(img)
    assert len(codes) == 1, f"{len(codes)} QR codes found"
    return codes[0].text


# WCAG 2.x contrast of every visible text node against its composited background (relative
# luminance of sRGB; 4.5:1, or 3:1 for large text); disabled controls are exempt, SVG and canvas
# (the timeline's and sparklines' own colours) are not text nodes here.
CONTRAST_JS = """
const lin = (v) => { v /= 255; return v <= 0.03928 ? v / 12.92 : ((v + 0.055) / 1.055) ** 2.4; };
const lum = (c) => 0.2126 * lin(c[0]) + 0.7152 * lin(c[1]) + 0.0722 * lin(c[2]);
const rgba = (s) => { const m = /rgba?\\(([^)]+)\\)/.exec(s); if (!m) return null;
  const p = m[1].split(',').map(Number); return [p[0], p[1], p[2], p.length > 3 ? p[3] : 1]; };
function background(el) {
  const layers = [];
  for (let e = el; e; e = e.parentElement) {
    const c = rgba(getComputedStyle(e).backgroundColor);
    if (c && c[3] > 0) { layers.push(c); if (c[3] >= 1) break; }
  }
  let out = [255, 255, 255];
  for (const c of layers.reverse()) out = out.map((v, i) => c[i] * c[3] + v * (1 - c[3]));
  return out;
}
const bad = []; let checked = 0;
const walk = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
for (let n = walk.nextNode(); n; n = walk.nextNode()) {
  const el = n.parentElement;
  if (!n.textContent.trim() || !el || el.closest('svg, canvas, :disabled, [hidden]')) continue;
  const r = el.getBoundingClientRect();
  if (!el.getClientRects().length || r.right <= 0 || r.bottom <= 0 || r.left >= innerWidth) continue;
  const st = getComputedStyle(el);
  if (st.visibility === 'hidden' || +st.opacity === 0) continue;
  const fg = rgba(st.color); const bgc = background(el);
  const a = fg[3]; const f = fg.slice(0, 3).map((v, i) => v * a + bgc[i] * (1 - a));
  const [hi, lo] = [lum(f), lum(bgc)].sort((x, y) => y - x);
  const ratio = (hi + 0.05) / (lo + 0.05);
  const px = parseFloat(st.fontSize); const large = px >= 24 || (px >= 18.66 && +st.fontWeight >= 700);
  checked++;
  if (ratio < (large ? 3 : 4.5)) bad.push([n.textContent.trim().slice(0, 40), +ratio.toFixed(2), st.color]);
}
return {checked, bad};
"""


def assert_readable(browser: Browser, page: str) -> None:
    """Every visible text of the page meets WCAG AA contrast, and nothing scrolls sideways."""
    out = browser.driver.execute_script(CONTRAST_JS)
    assert out["checked"] > 5, f"{page}: only {out['checked']} text nodes checked"
    assert out["bad"] == [], f"{page}: text below WCAG AA contrast: {out['bad']}"
    wide = browser.driver.execute_script("return [document.documentElement.scrollWidth, innerWidth]")
    assert wide[0] <= wide[1], f"{page}: {wide[0]} px wide in a {wide[1]} px window (scrolls sideways)"


def at_size(browser: Browser, size) -> None:
    browser.driver.execute_cdp_cmd(
        "Emulation.setDeviceMetricsOverride",
        {"width": size[0], "height": size[1], "deviceScaleFactor": 1, "mobile": False},
    )
    time.sleep(0.4)


def screenshot(browser: Browser, name: str, size=(1280, 800)) -> None:
    d = browser.driver
    d.execute_cdp_cmd(
        "Emulation.setDeviceMetricsOverride",
        {"width": size[0], "height": size[1], "deviceScaleFactor": 1, "mobile": False},
    )
    time.sleep(0.4)
    SHOTS.mkdir(parents=True, exist_ok=True)
    d.save_screenshot(str(SHOTS / f"webapp-{name}.png"))
    d.execute_cdp_cmd("Emulation.clearDeviceMetricsOverride", {})


def test_sign_in_says_why_it_failed_and_when_the_session_ended(world):
    srv, b = world["server"], world["browser"]
    sign_in(b, srv, "dr_a", "not-the-password")
    msg = wait_for(b, "document.getElementById('msg').hidden ? '' : document.getElementById('msg').textContent")
    assert msg == "Wrong user name or password."
    screenshot(b, "signin-error")
    # The failed sign-in's 401 is the one console error expected here (Chromium logs failed fetches).
    assert all("auth/login" in e and "401" in e for e in b.console_errors())
    sign_in(b, srv, "dr_a")
    wait_for(b, "document.body.dataset.rendered !== undefined", what="the patient list")
    assert b.driver.current_url == srv.url + "/app/"
    # The session ends on the server (its token revoked): the next page says it has expired.
    token = b.driver.get_cookie("kinetrack_session")["value"]
    api = srv.login("dr_a")
    api.token = token
    assert api.call("POST", "/auth/logout", {})[0] in (200, 204)
    b.driver.get(srv.url + "/app/alerts")
    wait_for(b, "location.pathname === '/app/login'", what="redirect to sign-in")
    msg = wait_for(b, "document.getElementById('msg').hidden ? '' : document.getElementById('msg').textContent")
    assert msg == "Your session has expired. Please sign in again."
    assert "next=%2Fapp%2Falerts" in b.driver.current_url
    b.console_errors()  # the expired session's 401 on /auth/me, as intended


def test_live_view_orientation_follows_the_emulated_device(world):
    srv, b, live = world["server"], world["browser"], world["live"]
    sign_in(b, srv, "dr_a")
    wait_for(b, "document.body.dataset.rendered !== undefined")
    live.start()
    b.driver.get(srv.url + "/app/patients/p1?measure")
    # Nothing is drawn during the stream's 30-s start-up window.
    wait_for(b, "window.kinetrackLive && window.kinetrackLive.quat", timeout_s=90, what="live samples")
    errors, truth_tilts, seen, shot = [], [], [], False
    # Until the page has shown the rotations (device time ~36-44 s) or the stream has been over
    # for 20 s (a loaded server draws behind real time).
    deadline = time.monotonic() + max(5.0, live.duration_s - (time.time() - live.t0_wall)) + 20
    moved = lambda: len(errors) >= 20 and max(truth_tilts) - min(truth_tilts) > 45.0  # noqa: E731
    while time.monotonic() < deadline and not (moved() and seen[-1] > 46.0):
        st = b.driver.execute_script("const s = window.kinetrackLive; return {quat: s.quat, t: s.t, fps: s.fps}")
        if st["t"] not in seen:
            seen.append(st["t"])
            truth = live.truth_at(st["t"])
            errors.append(tilt_error_deg(st["quat"], truth))
            truth_tilts.append(tilt_error_deg(truth, [1.0, 0.0, 0.0, 0.0]))
            if truth_tilts[-1] > 40.0 and not shot:  # mid-rotation: the picture worth keeping
                screenshot(b, "patient-live")
                shot = True
        time.sleep(0.25)
    if not shot:
        screenshot(b, "patient-live")
    assert len(errors) >= 10, f"only {len(errors)} distinct live states seen"
    # The device really moved during the comparison (rotations of ~90°), and the page followed it.
    assert max(truth_tilts) - min(truth_tilts) > 45.0, truth_tilts
    assert np.percentile(errors, 90) < 10.0, errors
    rendered = json.loads(b.driver.execute_script("return document.getElementById('live-3d').dataset.quat"))
    assert np.isclose(np.linalg.norm(rendered), 1.0, atol=1e-6)
    # The "down" vector, posture and activity now are shown (posture from the server's provisional
    # classifier of the latest second), and the traces hold the last seconds of samples.
    facts = b.driver.execute_script(
        "return ['live-down', 'live-posture', 'live-activity'].map(i => document.getElementById(i).textContent)"
    )
    down = np.array(json.loads(facts[0]))
    assert down.shape == (3,) and abs(np.linalg.norm(down) - 1.0) < 0.05, facts
    assert facts[1] in ("lying", "sitting", "standing", "upright, moving", "walking", "transition"), facts
    assert facts[2].endswith(" mg)"), facts
    # Each drawn message's newest sample went taken → arrived → analysed → pushed → in → drawn, in
    # that order on this one machine's clock (ms; the device time is rounded to 1 ms).
    steps = np.array(b.driver.execute_script("return window.kinetrackLive.breakdown"), np.float64)
    assert len(steps) >= 5 and steps.shape[1] == 7
    assert (np.diff(steps, axis=1) > -2.0).all(), steps[np.diff(steps, axis=1).min(axis=1) <= -2.0][:3]
    assert b.console_errors(ALLOWED_CONSOLE) == []


def test_clinician_b_cannot_open_clinician_a_patient_by_url(world):
    srv, b = world["server"], world["browser"]
    sign_in(b, srv, "dr_b")
    wait_for(b, "document.body.dataset.rendered !== undefined")
    ids = b.driver.execute_script(
        "return [...document.querySelectorAll('tr[data-patient-id]')].map(r => r.dataset.patientId)"
    )
    assert ids == ["p3"]
    # HTML in a name is shown as text, never as markup.
    name = b.driver.execute_script("return document.querySelector('tr[data-patient-id=p3] a').textContent")
    assert name == "Cara <b>Bold</b> & Co"
    assert b.driver.execute_script("return document.querySelectorAll('#patients b').length") == 0
    screenshot(b, "patients-clinician-b")
    texts = []
    for pid in ("p1", "no-such-patient"):
        b.driver.get(f"{srv.url}/app/patients/{pid}")
        wait_for(b, "document.body.dataset.notFound === '1'", what=f"not-found page for {pid}")
        texts.append(
            b.driver.execute_script("return document.getElementById('subtitle').textContent.replace(/“.*”/, '')")
        )
        assert b.driver.execute_script("return window.kinetrackLive === undefined")
    # Another clinician's patient looks exactly like one that does not exist.
    assert texts[0] == texts[1]
    assert srv.login("dr_b").call("GET", "/patients/p1")[0] == 404
    # The 404s of the two patient reads are the only console errors.
    assert all("404" in e for e in b.console_errors())


def test_fall_alert_reaches_the_inbox_without_reload_and_acknowledgement_is_audited(world):
    srv, b, fall = world["server"], world["browser"], world["fall"]
    from selenium.webdriver.common.by import By

    sign_in(b, srv, "dr_a")
    wait_for(b, "document.body.dataset.rendered !== undefined")
    b.driver.get(srv.url + "/app/alerts")
    wait_for(b, "document.body.dataset.ready === '1'", what="the alerts page")
    wait_for(b, "document.getElementById('live-state').textContent.startsWith('live')", what="the WebSocket")
    b.driver.execute_script("window.__noReload = 42")
    b.driver.find_element(By.ID, "sound").click()
    assert b.driver.find_element(By.ID, "sound").get_attribute("aria-pressed") == "true"
    fall.start()
    (t_fall,) = fall.event_times("fall") or [None]
    card = wait_for(
        b,
        "document.querySelector('.alert-card[data-rule=fall][data-patient-id=p4]')",
        timeout_s=fall.duration_s + 20,
        what="the fall alert card",
    )
    seen_wall = time.time()
    assert b.driver.execute_script("return window.__noReload") == 42, "the page was reloaded"
    assert "fresh" in card.get_attribute("class")
    assert "urgent" in card.get_attribute("class")
    assert not b.driver.execute_script("return document.getElementById('banner').hidden")
    assert b.driver.execute_script("return window.kinetrackAlerts.tones") >= 1  # the urgent tone played
    aid = card.get_attribute("data-alert-id")
    raised = srv.admin.ok("GET", f"/alerts/{aid}")["raised_at"]
    from datetime import datetime

    raised_wall = datetime.fromisoformat(raised.replace("Z", "+00:00")).timestamp()
    # On screen within a few seconds of being raised (the detector's own decision time comes first).
    assert seen_wall - raised_wall < 5.0, f"fall alert shown {seen_wall - raised_wall:.1f} s after it was raised"
    if t_fall is not None:  # and after the simulated impact (log only: the detector decides)
        print(
            f"fall: impact → screen {seen_wall - fall.wall_of(t_fall):.1f} s, raised → screen {seen_wall - raised_wall:.1f} s"
        )
    screenshot(b, "alerts")
    card.find_element(By.CSS_SELECTOR, "button.ack").click()
    wait_for(b, f"document.querySelector('.alert-card[data-alert-id=\"{aid}\"]').dataset.state === 'acknowledged'")
    stored = srv.admin.ok("GET", f"/alerts/{aid}")
    assert stored["state"] == "acknowledged" and stored["acknowledged_by"] == "dr_a"
    assert [h["action"] for h in stored["history"]][-1].startswith("acknowledge")
    assert stored["history"][-1]["by"] == "dr_a"
    audit = srv.admin.ok("GET", "/audit?patient_id=p4&limit=1000")["items"]
    acks = [a for a in audit if a["actor"] == "user:dr_a" and "ack" in a["action"]]
    assert acks, f"no audited acknowledgement among {[a['action'] for a in audit]}"
    # Resolve with a note: stored, in the history and in the audit log.
    note = b.driver.find_element(By.CSS_SELECTOR, f'.alert-card[data-alert-id="{aid}"] input[aria-label=Note]')
    note.send_keys("helped up, no injury")
    b.driver.find_element(By.CSS_SELECTOR, f'.alert-card[data-alert-id="{aid}"] button.resolve').click()
    wait_for(
        b,
        f"!document.querySelector('.alert-card[data-alert-id=\"{aid}\"]')",
        what="the resolved card to leave the open list",
    )
    stored = srv.admin.ok("GET", f"/alerts/{aid}")
    assert stored["state"] == "resolved" and stored["resolved_by"] == "dr_a"
    assert stored["history"][-1]["note"] == "helped up, no injury"
    audit = srv.admin.ok("GET", "/audit?patient_id=p4&limit=1000")["items"]
    assert any(a["action"] == "alert.resolved" and a["actor"] == "user:dr_a" for a in audit)
    b.driver.execute_script(
        "document.getElementById('filter').value = 'resolved'; document.getElementById('filter').dispatchEvent(new Event('change'))"
    )
    wait_for(
        b, f"document.querySelector('.alert-card[data-alert-id=\"{aid}\"]')", what="the card among resolved alerts"
    )
    b.driver.find_element(By.CSS_SELECTOR, f'.alert-card[data-alert-id="{aid}"] details.hist summary').click()
    wait_for(
        b, f"document.querySelector('.alert-card[data-alert-id=\"{aid}\"] details.hist').dataset.loaded", what="history"
    )
    # The card shows who did what, in the patient's zone.
    history = b.driver.execute_script(
        f"return document.querySelector('.alert-card[data-alert-id=\"{aid}\"] ol.history').textContent"
    )
    assert "dr_a: acknowledged" in history and "dr_a: resolved — “helped up, no injury”" in history
    assert "GMT" in history or "BST" in history
    assert b.console_errors(ALLOWED_CONSOLE) == []


def test_patient_list_shows_the_states_and_urgent_first(world):
    srv, b, short = world["server"], world["browser"], world["short"]
    sign_in(b, srv, "dr_a")
    wait_for(b, "document.body.dataset.rendered !== undefined")
    # p2's gateway sent 5 s of data and stopped: offline once the server's streaming window passed.
    wait_s = 32.0 - (time.time() - (short.t0_wall + short.duration_s))
    if wait_s > 0:
        time.sleep(wait_s)
    b.driver.refresh()
    wait_for(b, "document.body.dataset.rendered !== undefined")
    rows = b.driver.execute_script(
        "return [...document.querySelectorAll('tr[data-patient-id]')].map(r => [r.dataset.patientId, r.dataset.state,"
        " r.children[1].textContent, r.querySelector('.alerts').textContent, r.children[5].textContent])"
    )
    by_id = {r[0]: r for r in rows}
    assert set(by_id) == {"p1", "p2", "p4", "p5"}  # not p3: dr_b's patient
    live_streaming = time.time() - (world["live"].t0_wall + world["live"].duration_s) < 25.0
    if live_streaming:
        assert by_id["p1"][1] == "streaming" and by_id["p1"][2] == "streaming"
    assert by_id["p2"][1] == "offline" and by_id["p2"][2].startswith("offline since")
    assert "EST" in by_id["p2"][2] or "EDT" in by_id["p2"][2] or "GMT-" in by_id["p2"][2]
    assert by_id["p5"][1] == "never_seen" and by_id["p5"][2] == "never seen"
    # Last upload: the clock time in the patient's zone and how long ago; none for a patient never seen.
    assert by_id["p2"][4].endswith(" ago)") and any(z in by_id["p2"][4] for z in ("EST", "EDT", "GMT-")), by_id["p2"]
    assert by_id["p5"][4] == "—"
    # Most urgent first: open alerts by severity, then offline, streaming, never seen; then name.
    rank = {"offline": 1, "streaming": 2, "never_seen": 3}
    api = {p["id"]: p for p in srv.login("dr_a").ok("GET", "/patients")["items"]}
    want = sorted(
        api.values(),
        key=lambda p: (
            *(-p["open_alerts"].get(k, 0) for k in ("urgent", "warning", "info")),
            rank[p["state"]],
            p["name"],
        ),
    )
    assert [r[0] for r in rows] == [p["id"] for p in want]
    assert any(r[3] for r in rows), "no open alerts to order by (p2's no-data alert expected)"
    assert by_id["p4"][3] == ""  # its fall alert was resolved in the inbox test
    screenshot(b, "patients")
    assert_readable(b, "patients")
    screenshot(b, "patients-tablet", TABLET)
    at_size(b, TABLET)
    assert_readable(b, "patients at tablet width")
    b.driver.execute_cdp_cmd("Emulation.clearDeviceMetricsOverride", {})
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    # Keyboard: the first Tab reaches "Skip to content", shown on screen while focused.
    b.driver.find_element(By.TAG_NAME, "body").send_keys(Keys.TAB)
    skip = b.driver.execute_script(
        "const e = document.activeElement; return [e.className, e.getBoundingClientRect().left]"
    )
    assert skip[0] == "skip" and skip[1] >= 0, skip
    # A page of rows at a time, most urgent first; "Show more" adds the next page in the same order.
    b.driver.get(srv.url + "/app/?rows=2")
    wait_for(b, "document.body.dataset.rows === '2'", what="a 2-row page")
    assert b.driver.execute_script("return document.body.dataset.rendered") == "4"
    page1 = b.driver.execute_script(
        "return [...document.querySelectorAll('tr[data-patient-id]')].map(r => r.dataset.patientId)"
    )
    b.driver.find_element(By.ID, "more").click()
    wait_for(b, "document.body.dataset.rows === '4'", what="the second page")
    both = b.driver.execute_script(
        "return [...document.querySelectorAll('tr[data-patient-id]')].map(r => r.dataset.patientId)"
    )
    assert both[:2] == page1 and set(both) == set(by_id)
    assert b.driver.execute_script("return document.getElementById('more').getClientRects().length") == 0  # not shown
    b.driver.get(srv.url + "/app/")
    wait_for(b, "document.body.dataset.rendered !== undefined")

    search = b.driver.find_element(By.ID, "search")
    search.send_keys("müll")
    shown = b.driver.execute_script(
        "return [...document.querySelectorAll('tr[data-patient-id]')].map(r => r.dataset.patientId)"
    )
    assert shown == ["p2"]
    search.clear()
    search.send_keys("p5")
    shown = b.driver.execute_script(
        "return [...document.querySelectorAll('tr[data-patient-id]')].map(r => r.dataset.patientId)"
    )
    assert shown == ["p5"]
    assert b.console_errors(ALLOWED_CONSOLE) == []


def test_every_page_renders_without_console_errors(world):
    srv, b = world["server"], world["browser"]
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    sign_in(b, srv, "dr_a")
    wait_for(b, "document.body.dataset.rendered !== undefined")
    # p1's sparkline of today's seeded epochs.
    assert b.driver.execute_script("return document.querySelector('tr[data-patient-id=p1] canvas.spark') !== null")
    b.driver.get(srv.url + "/app/patients/p1#today")
    loaded = wait_for(
        b, "document.getElementById('panel-today').dataset.loaded", timeout_s=20, what="the Today timeline"
    )
    n_post, n_enmo, n_events, _ = (int(x) for x in loaded.split(","))
    assert n_post > 3 and n_enmo > 100 and n_events >= 1
    day = b.driver.execute_script("return document.getElementById('day-label').textContent")
    assert "Europe/Zurich" in day
    # The night's first posture run starts at local midnight: the left end of the clock axis.
    first_x = b.driver.execute_script("return +document.querySelector('#timeline svg rect').getAttribute('x')")
    assert abs(first_x - 110.0) < 1.0
    screenshot(b, "patient-today")
    assert_readable(b, "today")
    titles = b.driver.execute_script(
        "return [...document.querySelectorAll('#timeline svg title')].map(t => t.textContent)"
    )
    assert sum(t.startswith("walking bout") for t in titles) == n_events  # every seeded bout is drawn
    # Keyboard: the tabs follow the arrow keys.
    b.driver.find_element(By.ID, "tab-today").send_keys(Keys.ARROW_RIGHT)
    wait_for(b, "document.activeElement.id === 'tab-trends' && !document.getElementById('panel-trends').hidden")
    wait_for(b, "document.querySelector('#trends .trend')", timeout_s=20, what="the trends")
    flagged = b.driver.execute_script(
        "return Object.fromEntries([...document.querySelectorAll('#trends .trend')].map(c => [c.dataset.metric, +c.dataset.flagged]))"
    )
    assert flagged["walking_speed"] >= 1  # the injected decline is flagged …
    trend = srv.login("dr_a").ok("GET", "/patients/p1/trends")
    speed = next(m for m in trend["metrics"] if m["name"] == "walking_speed")
    first = speed["alarm"].index(True)
    assert first >= DECLINE_DAY  # … and not before it started
    assert speed["band_low"] < 1.05 < speed["band_high"]  # the baseline band holds the plans' 1.05 m/s
    screenshot(b, "patient-trends")
    assert_readable(b, "trends")
    b.driver.find_element(By.ID, "tab-trends").send_keys(Keys.ARROW_RIGHT)
    wait_for(b, "!document.getElementById('panel-report').hidden")
    # A chosen period (three seeded days in the patient's zone): the file downloaded is the
    # server's report of exactly that period.
    from datetime import datetime, timedelta
    from zoneinfo import ZoneInfo

    today = datetime.now(ZoneInfo("Europe/Zurich")).date()
    day_from, day_to = (today - timedelta(days=10)).isoformat(), (today - timedelta(days=8)).isoformat()
    b.driver.execute_script(
        f"document.getElementById('report-from').value = '{day_from}'; document.getElementById('report-to').value = '{day_to}'"
    )
    b.driver.find_element(By.CSS_SELECTOR, "#report-form button[type=submit]").click()
    done = wait_for(
        b,
        "document.getElementById('report-msg').className === 'msg ok' && document.getElementById('report-msg').textContent",
        30,
    )
    assert done == f"Report for {day_from} to {day_to} (Europe/Zurich) downloaded."
    got = b.driver.execute_script("return window.kinetrackReport")
    status, body = srv.login("dr_a").call("GET", f"/patients/p1/report?day_from={day_from}&day_to={day_to}")
    assert status == 200 and got["type"].startswith("text/html") and got["from"] == day_from
    assert abs(got["bytes"] - len(body)) <= 0.02 * len(body), (got, len(body))  # only its timestamps may differ
    screenshot(b, "patient-report")
    assert b.console_errors(ALLOWED_CONSOLE) == []

    # The fall of the inbox test is on p4's timeline as an alert, at its time in p4's zone.
    b.driver.get(srv.url + "/app/patients/p4#today")
    loaded = wait_for(b, "document.getElementById('panel-today').dataset.loaded", timeout_s=20, what="p4's day")
    assert int(loaded.split(",")[3]) >= 1
    titles = b.driver.execute_script(
        "return [...document.querySelectorAll('#timeline svg title')].map(t => t.textContent)"
    )
    assert any(" alert fall: " in t for t in titles), titles
    assert b.console_errors(ALLOWED_CONSOLE) == []

    sign_in(b, srv, "admin")
    wait_for(b, "document.body.dataset.rendered !== undefined")
    b.driver.get(srv.url + "/app/admin")
    wait_for(b, "document.body.dataset.ready === '1'", what="the admin page")
    users = b.driver.execute_script(
        "return [...document.querySelectorAll('#users tr[data-username]')].map(r => r.dataset.username)"
    )
    assert set(users) == {"admin", "dr_a", "dr_b"}
    # Pair a device: the token is shown once, as text and as a QR code that decodes to it.
    b.driver.execute_script(
        "document.getElementById('d-patient').value = 'p5'; document.getElementById('d-patient').dispatchEvent(new Event('change'))"
    )
    b.driver.find_element(By.ID, "d-label").send_keys("home gateway")
    b.driver.find_element(By.CSS_SELECTOR, "#device-form button[type=submit]").click()
    token = wait_for(b, "document.getElementById('token-text') && document.getElementById('token-text').textContent")
    payload = b.driver.execute_script("return document.getElementById('token').dataset.payload")
    assert payload.startswith("kinetrack-pair:?server=")
    qr = decode_qr(b.driver.execute_script("return document.getElementById('token-qr').src"))
    assert qr == payload
    from urllib.parse import parse_qs

    fields = parse_qs(payload.split("?", 1)[1])
    assert fields["token"] == [token] and fields["server"] == [srv.url]
    screenshot(b, "admin")
    assert_readable(b, "admin")
    # Users and roles, patients and their clinicians, from the page's forms.
    b.driver.find_element(By.ID, "u-name").send_keys("nurse_c")
    b.driver.find_element(By.ID, "u-display").send_keys("Nurse Cee")
    b.driver.find_element(By.ID, "u-pass").send_keys(PASSWORD)
    b.driver.find_element(By.CSS_SELECTOR, "#user-form button[type=submit]").click()
    wait_for(b, "document.querySelector('#users tr[data-username=nurse_c]')", what="the new user's row")
    b.driver.execute_script(
        "const s = document.querySelector('#users tr[data-username=nurse_c] select'); s.value = 'viewer';"
        " s.dispatchEvent(new Event('change'))"
    )
    wait_for(b, "document.getElementById('msg').textContent === 'nurse_c is now viewer.'")
    b.driver.find_element(By.CSS_SELECTOR, "#users tr[data-username=nurse_c] input[type=checkbox]").click()
    wait_for(b, "document.getElementById('msg').textContent === 'nurse_c is disabled.'")
    stored = next(u for u in srv.admin.ok("GET", "/users")["items"] if u["username"] == "nurse_c")
    assert stored["role"] == "viewer" and stored["disabled"]
    assert srv.login("dr_a").call("GET", "/patients/p6")[0] == 404
    b.driver.find_element(By.ID, "p-id").send_keys("p6")
    b.driver.find_element(By.ID, "p-name").send_keys("Finn New")
    b.driver.find_element(By.ID, "p-tz").clear()
    b.driver.find_element(By.ID, "p-tz").send_keys("Australia/Sydney")
    b.driver.find_element(By.CSS_SELECTOR, "#patient-form button[type=submit]").click()
    wait_for(b, "document.querySelector('#patients tr[data-patient-id=p6]')", what="the new patient's row")
    b.driver.execute_script(
        "document.getElementById('a-patient').value = 'p6'; document.getElementById('a-user').value = 'dr_a'"
    )
    b.driver.find_element(By.CSS_SELECTOR, "#assign-form button[type=submit]").click()
    wait_for(b, "document.getElementById('msg').textContent === 'dr_a now sees patient p6.'")
    assert srv.login("dr_a").ok("GET", "/patients/p6")["tz"] == "Australia/Sydney"
    # The token works for that device's uploads until revoked.
    did = wait_for(
        b,
        "document.querySelector('#devices tr[data-device-id]') && document.querySelector('#devices tr[data-device-id]').dataset.deviceId",
    )
    from kinetrack.bench.webapp_sim import Api

    gw_api = Api(srv.port, token)
    assert gw_api.call("PUT", f"/devices/{did}/streams/s1", {"start_utc": None})[0] == 200
    b.driver.execute_script("window.confirm = () => true")
    b.driver.find_element(By.CSS_SELECTOR, f"#devices tr[data-device-id='{did}'] button.danger").click()
    wait_for(
        b,
        f"(document.querySelector(\"#devices tr[data-device-id='{did}']\") || {{dataset: {{}}}}).dataset.revoked === 'true'",
    )
    assert gw_api.call("PUT", f"/devices/{did}/streams/s1", {"start_utc": None})[0] == 401
    b.driver.get(srv.url + "/app/alerts")
    wait_for(b, "document.body.dataset.ready === '1'")
    b.driver.get(srv.url + "/app/patients/p1")
    wait_for(b, "document.body.dataset.ready === '1'")
    screenshot(b, "patient-live-tablet", TABLET)
    assert b.console_errors(ALLOWED_CONSOLE) == []
    # Sign out: back on the sign-in page, told so, and the session is gone on the server too.
    token = b.driver.get_cookie("kinetrack_session")["value"]
    b.driver.find_element(By.ID, "signout").click()
    msg = wait_for(
        b,
        "location.pathname === '/app/login' && !document.getElementById('msg').hidden && document.getElementById('msg').textContent",
    )
    assert msg == "You have signed out."
    assert Api(srv.port, token).call("GET", "/auth/me")[0] == 401
