"""The patient report rendered in headless Chromium (Selenium + chromedriver, both Debian's):
no console errors, plots drawn by the bundled plotly.js, every string from a recording or a
user escaped, days cut at local midnight across DST changes and for a recording that starts
at 23:50, and the sleep figures against the simulator's truth. Saves a screenshot of each
section under docs/screenshots/ (report-*.png)."""

from __future__ import annotations

import shutil
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pytest

from kinetrack.analyse.activity import ActivityResult
from kinetrack.analyse.summary import daily_summary, person_summary
from kinetrack.present.report.localtime import Clock
from kinetrack.present.report.render import CHROMIUM_FLAGS, render_report

ROOT = Path(__file__).resolve().parents[1]
SHOTS = ROOT / "docs" / "screenshots"
XSS = "<script>window.__xss=1</script><img src=x onerror=window.__xss=2>"


def _driver():
    pytest.importorskip("selenium", reason="selenium (pip) is needed to drive Chromium")
    exe, drv = shutil.which("chromium"), shutil.which("chromedriver")
    if not exe or not drv:
        pytest.skip("Debian chromium + chromium-driver not installed (apt-get install -y chromium chromium-driver)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = exe
    for f in CHROMIUM_FLAGS:
        opts.add_argument(f)
    opts.add_argument("--window-size=1280,900")
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(drv), options=opts)


def _synthetic_result(t0: float, t1: float, nonwear=(), lying=()) -> ActivityResult:
    """Epoch tables as the analyser writes them, from t0 to t1 (5-s ENMO, 1-s posture)."""
    e_t = np.arange(t0, t1, 5.0)
    p_t = np.arange(t0, t1, 1.0)
    nw_e = np.zeros(len(e_t), bool)
    nw_p = np.zeros(len(p_t), bool)
    for a, b in nonwear:
        nw_e |= (e_t >= a) & (e_t < b)
        nw_p |= (p_t >= a) & (p_t < b)
    post = np.full(len(p_t), 1, np.int64)
    for a, b in lying:
        post[(p_t >= a) & (p_t < b)] = 0
    f = np.zeros(0)
    return ActivityResult(
        enmo={
            "index": np.floor(e_t / 5).astype(np.int64),
            "start_s": e_t,
            "enmo_mg": np.full(len(e_t), 20.0),
            "band": np.zeros(len(e_t), np.int64),
            "nonwear": nw_e,
        },
        posture={
            "index": np.floor(p_t).astype(np.int64),
            "start_s": p_t,
            "posture": post,
            "raw": post,
            "inclination_deg": np.zeros(len(p_t)),
            "nonwear": nw_p,
        },
        transitions={"start_s": f, "end_s": f, "from": f.astype(np.int64), "to": f.astype(np.int64)},
        ic_time_s=np.arange(t0 + 3600.0, t1, 600.0),
        bouts={
            k: f
            for k in (
                "start_s",
                "end_s",
                "duration_s",
                "cadence_spm",
                "stride_time_mean_s",
                "step_time_cv_pct",
                "step_time_asymmetry_pct",
                "walking_speed_m_s",
                "stride_length_m",
                "distance_m",
                "turn_duration_mean_s",
                "turn_angle_mean_deg",
            )
        }
        | {"n_steps": f.astype(np.int64), "n_turns": f.astype(np.int64), "n_clipped_steps": f.astype(np.int64)},
        nonwear_blocks={},
    )


@pytest.mark.parametrize(
    "start, tz, lengths",
    [
        (
            datetime(2026, 3, 28, 12, 0, tzinfo=timezone.utc),
            "Europe/Berlin",
            [23.0, 24.0, 24.0],
        ),  # spring forward on Sun 29 Mar
        (
            datetime(2026, 10, 24, 12, 0, tzinfo=timezone.utc),
            "Europe/Berlin",
            [25.0, 24.0, 24.0],
        ),  # fall back on Sun 25 Oct
    ],
)
def test_dst_days_are_local_midnight_to_midnight(start, tz, lengths):
    clock = Clock(start, tz)
    r = _synthetic_result(0.0, 3.5 * 86400.0)
    days = daily_summary(r, midnights_s=clock.midnights(0.0, 3.5 * 86400.0))
    assert [d["day_length_h"] for d in days[1:4]] == lengths
    # The fully worn DST day holds exactly its local length of wear.
    assert days[1]["wear_h"] == pytest.approx(lengths[0])
    assert days[1]["valid_day"]
    mids = clock.midnights(0.0, 3.5 * 86400.0)
    assert all(clock.local(m).hour == 0 and clock.local(m).minute == 0 for m in mids)


def test_recording_starting_2350_local_has_a_10_min_first_day():
    start = datetime(2026, 6, 1, 21, 50, tzinfo=timezone.utc)  # 23:50 in Berlin (CEST)
    clock = Clock(start, "Europe/Berlin")
    r = _synthetic_result(0.0, 86400.0 + 600.0)
    days = daily_summary(r, midnights_s=clock.midnights(0.0, 86400.0 + 600.0))
    assert days[0]["wear_h"] == pytest.approx(10 / 60) and not days[0]["valid_day"]
    assert days[1]["wear_h"] == pytest.approx(24.0) and days[1]["valid_day"]
    assert clock.date(clock.midnights(0, 1)[0] + 3600) == "Mon 01 Jun 2026"
    assert person_summary(days)["n_valid_days"] == 1


def _render(tmp: Path, **kw):
    start = datetime(2026, 6, 1, 21, 50, tzinfo=timezone.utc)
    clock = Clock(start, "Europe/Berlin")
    t1 = 3 * 86400.0
    r = _synthetic_result(0.0, t1, nonwear=[(40000.0, 47200.0)], lying=[(4000.0, 30000.0)])
    mids = clock.midnights(0.0, t1)
    days = daily_summary(r, midnights_s=mids)
    alerts = [{"rule": XSS, "time_s": 50000.0, "severity": "urgent", "message": "note " + XSS}]
    events = [{"kind": XSS, "time_s": 51000.0, "probability": 0.9}]
    return render_report(
        tmp,
        r,
        days,
        person_summary(days),
        events,
        alerts,
        qc={"frames": 10, XSS: XSS},
        meta={"device": XSS},
        clock=clock,
        midnights_s=mids,
        title="Report " + XSS,
        patient_name=XSS,
        notes=XSS,
        pdf=False,
        **kw,
    )


def test_strings_from_recordings_and_users_are_escaped(tmp_path):
    rep = _render(tmp_path)
    text = rep["html"].read_text()
    assert "<script>window.__xss" not in text and "<img src=x" not in text
    assert "&lt;script&gt;window.__xss=1&lt;/script&gt;" in text  # shown, as text
    assert "Europe/Berlin" in text


def test_report_renders_in_chromium_without_console_errors(tmp_path):
    rep = _render(tmp_path)
    d = _driver()
    try:
        d.get(rep["html"].resolve().as_uri())
        d.implicitly_wait(5)
        assert d.execute_script("return window.__xss === undefined")
        assert d.execute_script("return typeof Plotly") == "object"  # the bundled copy loaded, offline
        n_plots = d.execute_script("return document.querySelectorAll('.js-plotly-plot').length")
        assert n_plots >= 5
        errors = [m for m in d.get_log("browser") if m["level"] in ("SEVERE", "ERROR")]
        assert errors == []
        assert "<script>" in d.find_element("tag name", "h1").text  # the name, shown literally
        # Non-wear (2 h from device second 40000: 23:50 + 11:06:40 = Tue 02 Jun 10:56:40 CEST) grey on
        # that day's timeline, at its local hours.
        rects = d.execute_script(
            "return document.getElementById('day1').layout.shapes"
            ".filter(s => s.fillcolor === '#999').map(s => [s.x0, s.x1])"
        )
        start_h = 10 + 56 / 60 + 40 / 3600
        assert rects == [[pytest.approx(start_h, abs=0.01), pytest.approx(start_h + 2.0, abs=0.01)]]
        # Static PNG twins for print: loaded, hidden on screen.
        imgs = d.execute_script(
            "return [...document.querySelectorAll('img.print-only')]"
            ".map(i => [i.naturalWidth > 0, getComputedStyle(i).display])"
        )
        assert len(imgs) == 2 + len(rep["days"]) and all(ok and disp == "none" for ok, disp in imgs)
        ticks = d.execute_script("return document.getElementById('day1').layout.xaxis.ticktext")
        assert ticks[:3] == ["00:00", "02:00", "04:00"]
    finally:
        d.quit()


@pytest.mark.slow
def test_demo_report_sections_and_sleep_against_truth(tmp_path):
    from kinetrack.present.report.demo import simulated_days_report

    rep = simulated_days_report(tmp_path, pdf=True, edf=False)  # EDF: tests/test_export_edf.py
    assert "fhir_bundle.json" in rep["files"]
    head = {f["key"]: f for f in rep["headline"]["figures"]}
    assert all(f["value"] != "–" for f in head.values()), head  # no headline figure missing
    assert head["ws_all_avg"]["beyond"]  # the injected decline, against the baseline
    truth = rep["truth"]
    whole = [n for n in rep["nights"] if n["complete"]]
    assert len(whole) >= 3
    for n in whole:
        d = n["window"] - 1
        assert abs(n["bedtime_s"] - (d * 86400.0 + truth[d]["bedtime_s"])) < 600.0
        assert abs(n["wake_s"] - ((d + 1) * 86400.0 + truth[d + 1]["wake_s"])) < 600.0
    if rep["pdf"] is None:
        assert rep["pdf_problem"] == "chromium not installed"
    d = _driver()
    try:
        d.set_window_size(1280, 900)
        d.get(rep["html"].resolve().as_uri())
        d.implicitly_wait(5)
        errors = [m for m in d.get_log("browser") if m["level"] in ("SEVERE", "ERROR")]
        assert errors == []
        SHOTS.mkdir(parents=True, exist_ok=True)
        for sec in ("headline", "alerts", "activity", "trends", "sleep", "days", "tables"):
            el = d.find_element("id", sec)
            h = d.execute_script("return arguments[0].getBoundingClientRect().height", el)
            d.set_window_size(1280, int(min(h, 2400)) + 200)
            d.execute_script("arguments[0].scrollIntoView()", el)
            el.screenshot(str(SHOTS / f"report-{sec}.png"))
    finally:
        d.quit()


def test_unknown_start_is_said_and_days_stay_numbered(tmp_path):
    r = _synthetic_result(0.0, 2 * 86400.0)
    days = daily_summary(r, day_offset_s=3600.0)  # time 0 is 01:00 on the recording clock
    rep = render_report(tmp_path, r, days, person_summary(days), [], [], clock=Clock(day_offset_s=3600.0), pdf=False)
    text = rep["html"].read_text()
    assert "recording clock" in text
    assert [d["day"] for d in rep["days"]] == [d["day"] for d in days] == [0, 1, 2]
    assert rep["days"][0]["wear_h"] == pytest.approx(23.0)  # 01:00 to midnight
    assert [d["date"] for d in rep["days"]] == ["day 0", "day 1", "day 2"]


def test_headline_flags_a_change_beyond_the_baseline_only():
    from kinetrack.present.report.view import headline

    def days(last_steps, last_valid=True):
        base = [6000.0, 6150.0, 5900.0, 6050.0]
        vals = base + [last_steps]
        return [
            {"day": i, "valid_day": i < 4 or last_valid, "steps": v, "wear_h": 23.0} for i, v in enumerate(vals)
        ] + [{"day": 5, "valid_day": False, "steps": 10.0, "wear_h": 3.0}]  # invalid: never averaged

    drop = {f["key"]: f for f in headline(days(4000.0), [])["figures"]}
    assert drop["steps"]["beyond"] and drop["steps"]["concern"]
    assert drop["steps"]["value"] == "4,000" and drop["steps"]["baseline"] == "6,025"
    same = {f["key"]: f for f in headline(days(6020.0), [])["figures"]}
    assert same["steps"]["beyond"] is False
    h = headline(days(4000.0, last_valid=False), [])
    assert h["n_valid"] == 4 and h["baseline_days"] == 3  # the baseline shrinks to keep a current day


def test_headline_baseline_with_a_missing_value_keeps_the_current_day_out_of_it():
    from kinetrack.present.report.view import headline

    sleep_h = [np.nan, 7.0, 7.4, 7.6, 8.8]  # the first night cut by the recording
    days = [{"day": i, "valid_day": True, "sleep_h": v, "wear_h": 24.0} for i, v in enumerate(sleep_h)]
    f = {x["key"]: x for x in headline(days, [])["figures"]}["sleep_h"]
    assert f["baseline"] == "7.4" and f["value"] == "8.8"
    assert f["beyond"]  # (8.8 − 7.4) / (1.4826 · 0.2) ≈ 4.7 baseline SDs
