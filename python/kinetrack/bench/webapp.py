"""`kinetrack bench webapp`: the clinician web app in headless Chromium against a real
`kinetrack serve` on this machine.

1. Live view while the server streams `--patients` simulated patients (one watched, the others
   uploading in the background): frames/s of the page's render loop and sample-to-screen
   latency (the page's clock when the sample is drawn minus the sample's wall-clock time,
   `t_utc` = the stream's start + device time; p50 / p99 over every drawn sample), split into
   the page's own part (WebSocket message in → on screen) and the server's analysis lag (its
   status `lag_s`, polled each second).
2. Page load of the patient list with `--list-patients` patients: navigation start until the
   table is rendered (the page's own mark), median of `--repeats` loads.
3. Page memory during a bounded live view (`--memory-s`): JS heap (CDP Performance metrics)
   every 10 s; the first and last figures and the slope after the first minute.

Records are JSON objects (`metric`, `value`, `unit`, with the run's settings) printed and, with
--out, written to a file. The browser, the server and the gateways share this machine's cores,
so the figures are for this machine under that load, not for a clinician's PC."""

from __future__ import annotations

import argparse
import json
import logging
import os
import time
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--patients", type=int, default=100, help="simulated patients streaming (default 100)")
    p.add_argument("--live-s", type=float, default=60.0, help="seconds of live view measured (default 60)")
    p.add_argument("--chunk-s", type=float, default=0.2, help="upload period of the watched patient's gateway (s)")
    p.add_argument("--background-chunk-s", type=float, default=1.0, help="upload period of the other gateways (s)")
    p.add_argument("--list-patients", type=int, default=1000, help="patients in the list-load test (default 1000)")
    p.add_argument("--repeats", type=int, default=5, help="list page loads measured")
    p.add_argument("--memory-s", type=float, default=600.0, help="seconds of live view for the memory run")
    p.add_argument("--skip", action="append", default=[], choices=("live", "list", "memory"), help="skip a part")
    p.add_argument("--out", default=None, help="write the JSON records here")


# The list page's own marks (`window.kinetrackListTiming`): instants since navigation start,
# then the durations of the first render's parts.
LIST_STAGES = (
    ("html_ms", "at_html_received"),
    ("script_ms", "at_script_started"),
    ("modules_end_ms", "at_modules_loaded"),
    ("me_ms", "at_signed_in_user_read"),
    ("api_patients_end_ms", "at_patients_api_received"),
    ("api_today_end_ms", "at_today_api_received"),
    ("data_ms", "at_json_parsed"),
    ("built_ms", "at_table_built"),
    ("painted_ms", "at_table_painted"),
    ("sort_ms", "filter_sort"),
    ("rows_ms", "build_rows"),
    ("append_ms", "append_rows"),
    ("layout_ms", "style_layout"),
)


def _sign_in(browser, url: str, username: str) -> None:
    from selenium.webdriver.common.by import By

    from .webapp_sim import PASSWORD

    d = browser.driver
    d.get(url + "/app/login")
    d.find_element(By.ID, "username").send_keys(username)
    d.find_element(By.ID, "password").send_keys(PASSWORD)
    d.find_element(By.ID, "submit").click()
    deadline = time.monotonic() + 30
    while d.execute_script("return document.body.dataset.rendered === undefined"):
        if time.monotonic() > deadline:
            raise RuntimeError("sign-in did not reach the patient list")
        time.sleep(0.1)


def _wait(browser, script: str, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while True:
        v = browser.driver.execute_script(f"return ({script});")
        if v:
            return v
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out waiting for {what}")
        time.sleep(0.1)


def _heap_mb(browser) -> float:
    metrics = browser.driver.execute_cdp_cmd("Performance.getMetrics", {})["metrics"]
    return next(m["value"] for m in metrics if m["name"] == "JSHeapUsedSize") / 1e6


def _start_streaming(srv, n: int, watched_chunk_s: float, background_chunk_s: float):
    """n patients with devices; the watched one (p0000, dr_watch's) runs sit-stand-lie, the others a
    shared recording of the same scenario, each gateway looping its recording."""
    from ..sim import simulate
    from .webapp_sim import SimGateway, add_device, add_patient

    shared = simulate("sit-stand-lie", device="thesis-nelson2005", seed=7)
    gateways = []
    for k in range(n):
        pid = f"p{k:04d}"
        add_patient(srv, pid, f"Patient {k:04d}", "Europe/Zurich", ("dr_watch",) if k == 0 else ())
        token = add_device(srv, pid, f"d{k:04d}")
        gateways.append(
            SimGateway(
                srv.port,
                f"d{k:04d}",
                token,
                "sit-stand-lie",
                chunk_s=watched_chunk_s if k == 0 else background_chunk_s,
                loop=True,
                prebuilt=shared,
            )
        )
    for g in gateways:
        g.start()
        time.sleep(0.01)  # spread the gateways' upload phases
    return gateways


# The watched sample's way to the screen, stage by stage: (name, from, to) over the instants of
# one drawn message's newest sample — taken, upload sent (the gateway's), upload arrived,
# analysis began, session done, pushed, message in the page, on screen.
STAGES = (
    ("chunk_wait", "taken", "sent"),
    ("upload", "sent", "arrived"),
    ("ingest_queue", "arrived", "fed"),
    ("session", "fed", "analysed"),
    ("store_publish", "analysed", "pushed"),
    ("push", "pushed", "received"),
    ("draw", "received", "drawn"),
)


def breakdown(rows: list, sends) -> dict[str, np.ndarray]:
    """Per-stage delays (ms) of the page's `kinetrackLive.breakdown` rows ([taken, arrived, fed,
    analysed, pushed, received, drawn], unix ms), each matched to the gateway upload that carried
    its newest sample (`SimGateway.sends`: newest sample's instant, sent, answered; unix s): the
    first upload whose newest sample is not older than it (1 ms for rounding); rows without an
    upload or with a missing instant are left out. Also 'total' (taken → drawn) and
    'upload_answered' (sent → the gateway had its answer)."""
    if not rows or not sends:
        return {}
    s = np.asarray(list(sends), np.float64) * 1000.0
    s = s[np.argsort(s[:, 0])]
    names = ("taken", "arrived", "fed", "analysed", "pushed", "received", "drawn")
    out: dict[str, list] = {k: [] for k, _, _ in STAGES} | {"total": [], "upload_answered": []}
    for r in rows:
        if any(v is None for v in r):
            continue
        at = dict(zip(names, r))
        k = int(np.searchsorted(s[:, 0], at["taken"] - 1.0))
        if k == len(s) or (k == 0 and s[0, 0] - at["taken"] > 1000.0):
            continue  # not among the uploads recorded
        at["sent"] = s[k, 1]
        for name, a, b in STAGES:
            out[name].append(at[b] - at[a])
        out["total"].append(at["drawn"] - at["taken"])
        out["upload_answered"].append(s[k, 2] - s[k, 1])
    return {k: np.asarray(v) for k, v in out.items() if v}


def _live(browser, srv, args, rec, watched) -> None:
    browser.driver.get(srv.url + "/app/patients/p0000?measure")
    _wait(browser, "window.kinetrackLive && window.kinetrackLive.quat", 120, "live samples on the page")
    browser.driver.execute_script(
        "const s = window.kinetrackLive; s.latencies_ms.length = 0; s.page_latencies_ms.length = 0;"
        " if (s.breakdown) s.breakdown.length = 0"
    )
    fps, lag, t_end = [], [], time.monotonic() + args.live_s
    frames0 = browser.driver.execute_script("return window.kinetrackLive.frames")
    t0 = time.monotonic()
    while time.monotonic() < t_end:
        time.sleep(1.0)
        fps.append(browser.driver.execute_script("return window.kinetrackLive.fps"))
        status = srv.admin.ok("GET", "/patients/p0000/status")
        if status.get("lag_s") is not None:
            lag.append(1000.0 * status["lag_s"])  # the server's: sample taken → analysed
    frames1 = browser.driver.execute_script("return window.kinetrackLive.frames")
    elapsed = time.monotonic() - t0
    lat = np.asarray(browser.driver.execute_script("return window.kinetrackLive.latencies_ms"), np.float64)
    rec("live_fps_mean", (frames1 - frames0) / elapsed, "frames/s")
    rec("live_fps_p05", float(np.percentile(fps, 5)), "frames/s")
    if len(lat):
        rec("sample_to_screen_p50_ms", float(np.percentile(lat, 50)), "ms")
        rec("sample_to_screen_p99_ms", float(np.percentile(lat, 99)), "ms")
        rec("sample_to_screen_max_ms", float(np.max(lat)), "ms")
    rec("samples_drawn", float(len(lat)), "1")
    page = np.asarray(browser.driver.execute_script("return window.kinetrackLive.page_latencies_ms"), np.float64)
    if len(page):
        rec("message_to_screen_p50_ms", float(np.percentile(page, 50)), "ms")
        rec("message_to_screen_p99_ms", float(np.percentile(page, 99)), "ms")
    if lag:
        rec("server_lag_p50_ms", float(np.percentile(lag, 50)), "ms")
        rec("server_lag_max_ms", float(np.max(lag)), "ms")
    # Where the newest sample of each drawn message spent its time (p50 / p99 per stage).
    stages = breakdown(browser.driver.execute_script("return window.kinetrackLive.breakdown"), watched.sends)
    for name, v in stages.items():
        rec(f"newest_sample_{name}_p50_ms", float(np.percentile(v, 50)), "ms")
        rec(f"newest_sample_{name}_p99_ms", float(np.percentile(v, 99)), "ms")
    if stages:
        rec("newest_sample_messages_traced", float(len(stages["total"])), "1")


def _memory(browser, srv, args, rec) -> None:
    browser.driver.execute_cdp_cmd("Performance.enable", {})
    browser.driver.get(srv.url + "/app/patients/p0000")
    _wait(browser, "window.kinetrackLive && window.kinetrackLive.quat", 120, "live samples on the page")
    t0 = time.monotonic()
    series = []
    while time.monotonic() - t0 < args.memory_s:
        browser.driver.execute_cdp_cmd("HeapProfiler.collectGarbage", {})
        series.append((time.monotonic() - t0, _heap_mb(browser)))
        log.info("memory run: %.0f s, JS heap %.1f MB", *series[-1])
        time.sleep(10.0)
    t = np.array([s[0] for s in series])
    mb = np.array([s[1] for s in series])
    rec("memory_run_s", float(t[-1]), "s")
    rec("js_heap_first_mb", float(mb[0]), "MB")
    rec("js_heap_last_mb", float(mb[-1]), "MB")
    rec("js_heap_max_mb", float(mb.max()), "MB")
    after = t >= 60.0
    if after.sum() >= 3:
        slope = np.polyfit(t[after] / 3600.0, mb[after], 1)[0]
        rec("js_heap_slope_after_1min_mb_per_h", float(slope), "MB/h")


def _list_load(browser, srv, args, rec) -> None:
    from .webapp_sim import add_patient

    have = srv.admin.ok("GET", "/patients?limit=1000")
    n_have = len(have["items"])
    for k in range(n_have, args.list_patients):
        add_patient(srv, f"q{k:04d}", f"Listed {k:04d}", ("Europe/Zurich", "America/New_York", "Asia/Tokyo")[k % 3])
    _sign_in(browser, srv.url, "admin")
    times, stages = [], []
    for _ in range(args.repeats):
        browser.driver.get(srv.url + "/app/")
        _wait(
            browser,
            f"document.body.dataset.rendered === '{args.list_patients}' && window.kinetrackListLoaded",
            120,
            "the list",
        )
        times.append(browser.driver.execute_script("return window.kinetrackListLoaded"))
        stages.append(
            _wait(browser, "window.kinetrackListTiming.painted_ms && window.kinetrackListTiming", 30, "paint")
        )
    rec("patient_list_load_ms_median", float(np.median(times)), "ms")
    rec("patient_list_load_ms_max", float(np.max(times)), "ms")
    # Where the page's time goes (medians; instants are ms since navigation start).
    for key, name in LIST_STAGES:
        vals = [s[key] for s in stages if s.get(key) is not None]
        if vals:
            rec(f"patient_list_{name}_ms_median", float(np.median(vals)), "ms")
    # The two API reads the list makes, timed from Python against the same server (its share;
    # /web/today answers from its 20-s per-user cache after the first read).
    for path, name in (("/patients?limit=1000", "api_patients_1000_ms"), ("/web/today", "api_web_today_ms")):
        api_times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            srv.admin.ok("GET", path)
            api_times.append(1000.0 * (time.perf_counter() - t0))
        rec(f"{name}_median", float(np.median(api_times)), "ms")


def run(args: argparse.Namespace) -> int:
    from ..errors import KinetrackError
    from .webapp_browser import Browser, browser_missing
    from .webapp_sim import add_user, start_server

    missing = browser_missing()
    if missing:
        raise KinetrackError(f"bench webapp needs headless Chromium: {missing}")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    records: list[dict] = []

    def rec(metric: str, value: float, unit: str) -> None:
        r = {
            "benchmark": "webapp",
            "metric": metric,
            "value": float(value),
            "unit": unit,
            "patients_streaming": args.patients,
            "watched_chunk_s": args.chunk_s,
            "background_chunk_s": args.background_chunk_s,
            "load_avg_1min": os.getloadavg()[0],
        }
        records.append(r)
        print(json.dumps(r))

    srv = start_server()
    gateways = []
    try:
        add_user(srv, "dr_watch", display_name="Dr Watch")
        with Browser() as browser:
            # A loaded machine answers slowly; the figures are what is measured, not the timeouts.
            browser.driver.set_page_load_timeout(180)
            browser.driver.set_script_timeout(180)
            _sign_in(browser, srv.url, "dr_watch")
            if "live" not in args.skip or "memory" not in args.skip:
                gateways = _start_streaming(srv, args.patients, args.chunk_s, args.background_chunk_s)
            if "live" not in args.skip:
                _live(browser, srv, args, rec, gateways[0])
            if "memory" not in args.skip:
                _memory(browser, srv, args, rec)
            for g in gateways:
                g.stop()
            errors = [e for g in gateways for e in g.errors]
            rec("gateway_upload_errors", float(len(errors)), "1")
            if errors:
                log.warning("gateway errors (first 3): %s", errors[:3])
            gateways = []
            if "list" not in args.skip:
                _list_load(browser, srv, args, rec)
    finally:
        for g in gateways:
            g.stop()
        srv.stop()
    if args.out:
        Path(args.out).write_text(json.dumps(records, indent=1))
    return 0
