"""`kinetrack report`: the tables, data dictionary and HTML from a simulated patient and from a
real recording directory; bad input on one line."""

from __future__ import annotations

import argparse
import json
import re
from datetime import datetime

import numpy as np
import pyarrow.csv as pcsv
import pytest

from kinetrack.analyse.summary import DICTIONARY
from kinetrack.commands import report
from kinetrack.errors import KinetrackError

# The patient report's sections, in page order (present/report/templates/report.html.j2).
SECTIONS = ("headline", "alerts", "activity", "trends", "sleep", "days", "tables")


def _args(*argv):
    p = argparse.ArgumentParser()
    report.add_parser(p.add_subparsers())
    return p.parse_args(["report", *argv])


@pytest.mark.slow
def test_simulated_patient_report(tmp_path, capsys):
    a = _args("--simulate-patient", "2", "--day-fraction", "0.05", "--no-falls", "-o", str(tmp_path))
    assert a.func(a) == 0
    for name in ("daily", "person", "data_dictionary", "walking_bouts"):
        assert (tmp_path / f"{name}.csv").is_file() and (tmp_path / f"{name}.parquet").is_file()
    daily = pcsv.read_csv(tmp_path / "daily.csv")
    dictionary = pcsv.read_csv(tmp_path / "data_dictionary.csv").to_pylist()
    described = {r["name"] for r in dictionary if r["table"] == "daily"}
    assert set(daily.column_names) == described == set(DICTIONARY)
    assert all(r["unit"] and r["definition"] for r in dictionary)
    truth = pcsv.read_csv(tmp_path / "truth.csv").to_pylist()
    steps = daily.column("steps").to_pylist()
    for s, t in zip(steps, truth):
        assert s == pytest.approx(t["steps"], rel=0.05)
    html = (tmp_path / "report.html").read_text()
    assert re.findall(r'<section id="(\w+)"', html) == list(SECTIONS)
    assert html.count('class="plot day') == 2 and 'draw("day1"' in html  # a timeline per day
    assert (tmp_path / "report_files" / "plotly.min.js").is_file()  # offline: no CDN
    files = json.loads((tmp_path / "analysis.json").read_text())["files"]
    assert {"report.html", "report_files/plotly.min.js", "daily.csv"} <= set(files)
    assert all((tmp_path / f).is_file() for f in files)
    assert "steps" in capsys.readouterr().out


def test_recording_directory_report(tmp_path):
    from kinetrack import _core
    from kinetrack.calibrate import load_profile
    from kinetrack.io.recording_writer import RecordingWriter
    from kinetrack.sim import simulate

    s = simulate("walking", device="thesis-nelson2005", seed=1)
    wire = _core.encode_thesis(np.asarray(s.ticks), np.asarray(s.data))
    rec = tmp_path / "rec"
    w = RecordingWriter(rec, load_profile("thesis-nelson2005"), port="test://sim", placement="lower_back")
    for i in range(0, len(wire), 4096):
        w.write(wire[i : i + 4096])
    w.finalise()
    out = tmp_path / "out"
    a = _args(str(rec), "-o", str(out), "--no-falls")
    assert a.func(a) == 0
    daily = pcsv.read_csv(out / "daily.csv").to_pylist()
    assert len(daily) == 1 and daily[0]["steps"] > 0
    html = (out / "report.html").read_text()
    assert "clip_fraction_acc_x" in html
    # Days are on the recording's clock: meta.json's start time (UTC, no zone recorded).
    start = json.loads((rec / "meta.json").read_text())["start_time_utc"]
    assert datetime.fromisoformat(start.replace("Z", "+00:00")).strftime("%d %b %Y") in html


def test_bad_input_is_one_line(tmp_path):
    with pytest.raises(KinetrackError, match="RECORDING"):
        a = _args("-o", str(tmp_path))
        a.func(a)
    with pytest.raises(KinetrackError, match="upright-axis"):
        a = _args("--simulate-patient", "1", "--upright-axis", "0,0", "-o", str(tmp_path))
        a.func(a)
    with pytest.raises(KinetrackError):
        a = _args(str(tmp_path / "missing"), "-o", str(tmp_path))
        a.func(a)


@pytest.mark.slow
def test_saturated_fall_in_a_patient_day_report(tmp_path):
    """A patient day on the thesis hardware: the fall's impact clips at ±1.7 g, the report's
    QC says how much, and the fall and the long lie after it still come out as alerts."""
    from kinetrack.analyse.report import build_report, clip_fractions
    from kinetrack.sim import scenario, thesis_device

    m = scenario("patient-day", seed=0, day_fraction=0.005, rate_hz=100.0)
    t, a, g, _ = thesis_device.reduce(m.time_s, m.acc_m_s2, m.gyr_rad_s, seed=0)
    (fall,) = [e for e in m.events if e["type"] == "fall"]
    qc = clip_fractions(a, g, thesis_device.ACC_RANGE_M_S2, thesis_device.GYR_RANGE_RAD_S)
    assert np.linalg.norm(m.acc_m_s2, axis=1).max() > 3 * 9.80665  # the truth is far beyond the part
    assert max(v for k, v in qc.items() if k.startswith("clip_fraction_acc")) > 0
    rep = build_report(tmp_path, t, a, g, None, "saturated fall", (0.0, 0.0, 1.0), qc)
    falls = [e for e in rep["events"] if e.get("kind") == "fall"]
    assert len(falls) == 1 and abs(falls[0]["time_s"] - fall["impact_time_s"]) < 1.0
    assert {"fall", "long_lie"} <= {x["rule"] for x in rep["alerts"]}
    assert "clip_fraction_acc_x" in (tmp_path / "report.html").read_text()


@pytest.mark.slow
def test_streamed_report_finds_the_nights_of_simulated_days(tmp_path):
    """Three simulated clock days through a Session (no samples kept): the sleep epochs it
    hands out give the report nights whose bedtime and wake are the simulator's."""
    from kinetrack.analyse.report import build_report
    from kinetrack.present.report.demo import simulated_days

    t, a, g, _, plans = simulated_days(3, seed=3, rate_hz=25.0)
    rep = build_report(tmp_path, t, a, g, None, "three days", with_falls=False)
    truth = [p.truth() for p in plans]
    whole = [n for n in rep["nights"] if n["complete"]]
    assert len(whole) == 2
    for n in whole:
        d = n["window"] - 1
        assert abs(n["bedtime_s"] - (d * 86400.0 + truth[d]["bedtime_s"])) < 600.0
        assert abs(n["wake_s"] - ((d + 1) * 86400.0 + truth[d + 1]["wake_s"])) < 600.0
    assert '<div class="plot" id="nights">' in (tmp_path / "report.html").read_text()
