"""`kinetrack demo` end to end: emulator on a pty → recorder → process → figures → HTML summary,
all as real subprocesses; and its bad input."""

from __future__ import annotations

import base64
import html
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.csv as pcsv
import pytest

# The patient report's sections, in page order (present/report/templates/report.html.j2).
SECTIONS = ("headline", "alerts", "activity", "trends", "sleep", "days", "tables")


def run_cli(*args: str, timeout: float = 180, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "kinetrack", *args], capture_output=True, text=True, timeout=timeout, cwd=cwd
    )


@pytest.mark.slow
def test_demo_end_to_end(tmp_path):
    """The default demo: a compressed simulated patient day streamed by the emulated thesis
    device, recorded, processed and reported, checked against the simulator's truth. Run as
    `make demo` runs it: a relative output folder, from the folder that will hold it."""
    out = tmp_path / "demo-out"
    r = run_cli("demo", "-o", "demo-out", timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    printed = [Path(p) for p in r.stdout.split()]
    assert printed and all(p.is_file() and p.stat().st_size > 0 for p in printed), r.stdout
    names = {p.name for p in printed}
    for expected in (
        "raw.bin",
        "meta.json",
        "samples.parquet",
        "tracks.parquet",
        "qc.json",
        "summary.html",
        "fig6-2-orientation-arrows.png",
        "fig6-3-down-vector.png",
        "orientation-error.png",
        "report.html",
        "daily.csv",
        "data_dictionary.csv",
        "walking_bouts.csv",
        "events.csv",
        "alerts.csv",
        "truth_comparison.json",
        "plotly.min.js",
    ):
        assert expected in names, (expected, names)

    # The recording holds what the emulator sent: its ticks are the simulator's, in order.
    from kinetrack.estimate.recording_arrays import open_recording
    from kinetrack.estimate.tracks import read_tracks
    from kinetrack.present.truth import load_truth, match_by_tick

    rec = open_recording(out / "recording")
    tick = rec.samples.column("tick").to_numpy()
    truth = load_truth(out / "truth")
    idx = match_by_tick(truth, tick, rec.samples.column("time_s").to_numpy())
    assert (idx >= 0).mean() > 0.95 and np.all(np.diff(idx[idx >= 0]) > 0)
    assert idx.max() >= len(truth) - 5  # it recorded to (nearly) the end

    qc = json.loads((out / "recording" / "qc.json").read_text())
    assert qc["decoder"]["frames"] == len(read_tracks(out / "recording"))
    # 14 min streamed at 8× through a 4 KiB pty buffer: on a loaded 2-core machine a reader
    # stall can overrun it (measured once: 1 framing error in 26,014 frames while another
    # test ran); the decoder resynchronises, and the recording must stay essentially whole.
    assert qc["decoder"]["framing_errors"] <= max(2, qc["decoder"]["frames"] // 1000)
    err = qc["inclination_error"]
    assert err["samples"] > 0.95 * len(tick) and err["rmse_deg"] < 5.0

    page = (out / "summary.html").read_text()
    text = html.unescape(re.sub("<[^>]+>", " ", page))
    assert "framing errors" in text and "inclination RMSE" in text and "the fall at" in text
    assert f"{err['rmse_deg']:.2f}°" in text and f"{err['max_deg']:.2f}°" in text
    images = re.findall(r"src='data:image/png;base64,([^']+)'", page)
    assert len(images) == len([p for p in printed if p.suffix == ".png" and p.parent.name == "figures"])
    assert all(base64.b64decode(i)[:8] == b"\x89PNG\r\n\x1a\n" for i in images)

    # The activity report of the recorded day against the simulator's truth of it.
    cmp = json.loads((out / "truth_comparison.json").read_text())
    t, m = cmp["truth"], cmp["measured"]
    assert cmp["scenario"] == "patient-day" and t["falls"] == 1
    for k in ("lying_min", "sitting_min", "walking_min"):
        assert m[k] == pytest.approx(t[k], rel=0.15, abs=0.3), k
    assert m["steps"] == pytest.approx(t["steps"], rel=0.05)
    assert 0 < m["sit_to_stand"] <= t["sit_to_stand"]
    assert m["fall_events"] == 1 and "fall" in m["alerts"]
    report = (out / "report" / "report.html").read_text()
    # The patient report's page (present/report): a compressed day gives one (partial) day
    # without a day-by-day trend.
    assert re.findall(r'<section id="(\w+)"', report) == [s for s in SECTIONS if s != "trends"]
    assert report.count('class="plot day') == 1 and (out / "report" / "report_files" / "plotly.min.js").is_file()

    # The summary points to both reports; the patient report of simulated clock days has
    # whole days, a night, every headline figure and a change against the baseline.
    links = re.findall(r"<li><a href='([^']+)'>", page)
    assert links == ["report/report.html", "patient-report/report.html"]
    assert all((out / link).is_file() for link in links)
    patient = out / "patient-report"
    assert patient / "report.html" in printed
    days = pcsv.read_csv(patient / "daily.csv").to_pylist()
    assert len(days) >= 2 and all(d["steps"] > 0 for d in days)
    text = (patient / "report.html").read_text()
    assert re.findall(r'<section id="(\w+)"', text) == list(SECTIONS)
    head = text.split('<section id="headline">')[1].split("</section>")[0]
    values = re.findall(r'<div class="value">([^<]*)<', head)
    assert values and not [v for v in values if v.strip().startswith("–")], values
    assert "beyond normal</span>" in head  # the declining last day against the baseline
    assert '<div class="plot" id="nights">' in text


def test_demo_unknown_scenario(tmp_path):
    r = run_cli("demo", "-o", str(tmp_path / "o"), "--scenario", "moonwalk")
    assert r.returncode == 2
    assert "unknown scenario" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_demo_refuses_to_overwrite_foreign_data(tmp_path):
    (tmp_path / "recording").mkdir()
    (tmp_path / "recording" / "precious.txt").write_text("keep me")
    r = run_cli("demo", "-o", str(tmp_path))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert (tmp_path / "recording" / "precious.txt").read_text() == "keep me"


def test_summary_shows_counters_errors_and_embeds_figures(tmp_path):
    from kinetrack.present.summary import write_summary

    png = tmp_path / "f.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    qc = {
        "decoder": {"frames": 1689, "framing_errors": 3, "gaps": 2, "bytes_skipped": 44, "tick_wraps": 0},
        "timing": {
            "samples": 1689,
            "duration_s": 56.43,
            "rate_mean_hz": 29.914,
            "dt_mean_s": 0.03343,
            "dt_jitter_s": 0.000632,
            "dt_min_s": 0.0332,
            "dt_max_s": 0.0371,
            "timing_gaps": 2,
            "gap_time_s": 0.4,
        },
        "rest_fraction": 0.5,
    }
    errors = {"samples": 1600, "rmse_deg": 2.4365, "max_deg": 3.2915}
    page = write_summary(tmp_path / "s.html", "T <&>", qc, [png], errors=errors).read_text()
    text = html.unescape(re.sub("<[^>]+>", " ", page))
    for needle in (
        "frames 1,689",
        "framing errors 3",
        "gaps 2",
        "bytes skipped 44",
        "29.91 Hz",
        "33.43 ± 0.63 ms",
        "inclination RMSE 2.44°",
        "inclination max 3.29°",
        "T <&>",
    ):
        assert needle in " ".join(text.split()), needle
    (data,) = re.findall(r"src='data:image/png;base64,([^']+)'", page)
    assert base64.b64decode(data) == png.read_bytes()
    # Without truth the page says so rather than showing numbers.
    plain = write_summary(tmp_path / "p.html", "T", qc, [], errors=None).read_text()
    assert "No ground truth" in plain and "RMSE" not in plain
