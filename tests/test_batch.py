"""`kinetrack batch`: a study folder of real device files (three formats, one with a corrupt
packet, one file that cannot be analysed, one that is not a recording) through the pipeline
with one settings file, on two local worker processes; resumable; study outputs."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from kinetrack.batch import load_settings, parse_settings, run_batch, summary_table
from kinetrack.cli import main
from kinetrack.errors import KinetrackError

DATA = Path(os.environ.get("KINETRACK_DATA", "/work/shared/data")) / "device-files"
if not DATA.is_dir():
    pytest.skip(f"device files not found at {DATA}", allow_module_level=True)

pytestmark = pytest.mark.slow  # worker processes and whole recordings: seconds per test

SETTINGS = """
[session]
placement = "lower_back"
with_falls = false
tz = "America/New_York"
[output]
html = true
"""


def make_study(root: Path) -> Path:
    data = root / "data"
    (data / "site1").mkdir(parents=True)
    (data / "site2").mkdir()
    for f in ("gnactv_sample.bin", "mtx_corrupted.bin"):
        shutil.copy(DATA / f, data / "site1" / f)
    shutil.copy(DATA / "actigraph.gt3x", data / "site2" / "p7.dat")  # content decides, not the name
    (data / "site2" / "notes.md").write_bytes(b"\x00\x01binary, not a recording" * 10)
    (data / "site2" / "empty.cwa").write_bytes((DATA / "ax3_sample.cwa").read_bytes()[:1024])  # header only
    return data


def add_kinetrack_recording(data: Path) -> None:
    from kinetrack.bench.memory import make_recording

    make_recording(data / "site3" / "rec1", 0.02)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    data = make_study(root)
    add_kinetrack_recording(data)
    (root / "settings.toml").write_text(SETTINGS)
    out = root / "out"
    res = run_batch(data, out, load_settings(root / "settings.toml"), workers=2, quiet=True)
    return root, data, out, res


def test_every_recording_is_analysed_and_a_bad_one_is_listed(study):
    root, data, out, res = study
    rows = {r["id"]: r for r in res["rows"]}
    assert set(rows) == {
        "site1__gnactv_sample.bin",
        "site1__mtx_corrupted.bin",
        "site2__p7.dat",
        "site2__empty.cwa",
        "site3__rec1",
    }
    assert rows["site3__rec1"]["kind"] == "kinetrack" and rows["site3__rec1"]["status"] == "ok"
    assert rows["site2__empty.cwa"]["status"] == "error"
    assert "no samples" in rows["site2__empty.cwa"]["error"]
    for k in ("site1__gnactv_sample.bin", "site1__mtx_corrupted.bin", "site2__p7.dat"):
        assert rows[k]["status"] == "ok", rows[k]
    assert rows["site1__mtx_corrupted.bin"]["samples"] == 34168 and rows["site1__mtx_corrupted.bin"]["issues"] == 1
    assert rows["site2__p7.dat"]["samples"] == 4860
    assert any(p.endswith("notes.md") for p, _ in res["passed"])
    table = summary_table(res["rows"])
    assert "4 analysed, 0 already done, 1 failed" in table and "no samples" in table
    # Two worker processes did the work.
    pids = {
        json.loads((out / "recordings" / k / "recording.json").read_text())["worker_pid"]
        for k in rows
        if rows[k]["status"] == "ok"
    }
    assert os.getpid() not in pids


def test_study_outputs_person_days_persons_dictionary_reports(study):
    root, data, out, res = study
    days = pd.read_parquet(out / "study" / "person_days.parquet")
    persons = pd.read_csv(out / "study" / "persons.csv")
    dic = pd.read_csv(out / "study" / "data_dictionary.csv")
    assert sorted(persons["person"]) == ["site1__gnactv_sample", "site1__mtx_corrupted", "site2__p7", "site3__rec1"]
    assert set(days["person"]) == set(persons["person"])
    # Local dates in the settings' zone: the GENEActiv recording starts 2019-05-21 16:16 at GMT-4.
    gn = days[days["person"] == "site1__gnactv_sample"]
    assert list(gn["date"]) == ["2019-05-21"]
    assert {"person", "date", "enmo_mean_mg"} <= set(dic["name"])
    for c in days.columns:
        assert c in set(dic["name"]) or c in ("day",), c
    for k in ("site1__gnactv_sample.bin", "site2__p7.dat"):
        assert (out / "recordings" / k / "report.html").stat().st_size > 1000
    assert "site2__p7" in (out / "study" / "reports.html").read_text()
    echoed = json.loads((out / "settings.json").read_text())
    assert echoed["session"]["tz"] == "America/New_York" and echoed["read"]["chunk_samples"] == 60000


def test_resume_skips_done_recordings_and_redoes_changed_ones(study):
    root, data, out, res = study
    before = pd.read_csv(out / "study" / "person_days.csv")
    again = run_batch(data, out, load_settings(root / "settings.toml"), workers=1, quiet=True)
    st = {r["id"]: r["status"] for r in again["rows"]}
    assert st["site1__gnactv_sample.bin"] == st["site2__p7.dat"] == st["site3__rec1"] == "skipped (done)"
    assert st["site2__empty.cwa"] == "error"  # failures are retried
    pd.testing.assert_frame_equal(before, pd.read_csv(out / "study" / "person_days.csv"))
    # Other content: only that recording is analysed again.
    shutil.copy(DATA / "gnactv_sample.bin", data / "site1" / "mtx_corrupted.bin")
    third = run_batch(data, out, load_settings(root / "settings.toml"), workers=1, quiet=True)
    st = {r["id"]: r for r in third["rows"]}
    assert st["site1__mtx_corrupted.bin"]["status"] == "ok" and st["site1__mtx_corrupted.bin"]["samples"] == 900
    assert st["site1__gnactv_sample.bin"]["status"] == "skipped (done)"
    shutil.copy(DATA / "mtx_corrupted.bin", data / "site1" / "mtx_corrupted.bin")
    # Other settings: everything again.
    s2 = parse_settings({"session": {"with_falls": False, "tz": "UTC"}})
    fourth = run_batch(data, out, s2, workers=1, quiet=True)
    assert all(r["status"] in ("ok", "error") for r in fourth["rows"])


def test_settings_are_validated_naming_the_key(tmp_path):
    with pytest.raises(KinetrackError, match=r"\[session\]: unknown keys \['plasement'\]"):
        parse_settings({"session": {"plasement": "wrist"}})
    with pytest.raises(KinetrackError, match="with_falls must be bool"):
        parse_settings({"session": {"with_falls": "yes"}})
    with pytest.raises(KinetrackError, match="unknown time zone"):
        parse_settings({"session": {"tz": "Europe/Atlantis"}})
    with pytest.raises(KinetrackError, match="unknown sections"):
        parse_settings({"sesion": {}})
    bad = tmp_path / "s.toml"
    bad.write_text("[session\n")
    with pytest.raises(KinetrackError, match="not valid TOML"):
        load_settings(bad)


def test_cli_prints_the_summary_and_exits_1_when_a_recording_failed(tmp_path, capsys):
    data = make_study(tmp_path)
    shutil.rmtree(data / "site1")
    rc = main(["batch", str(data), "-o", str(tmp_path / "o"), "--workers", "1", "--quiet", "--tz", "UTC"])
    outp = capsys.readouterr().out
    assert rc == 1
    assert "site2__p7.dat" in outp and "1 analysed, 0 already done, 1 failed" in outp
    assert main(["batch", str(tmp_path / "nowhere"), "-o", str(tmp_path / "o2")]) == 2


def test_person_days_are_local_days_across_a_dst_change(tmp_path):
    """A device clock set in Berlin on 28 March 2026 (it does not jump at the DST change):
    bursts every 30 min for 3 days. Person-days are the local calendar days; 29 March has 23 h;
    after the change the device clock reads an hour behind the wall clock, so the last burst
    (device 30 March 23:30) falls on the local 31 March."""
    from datetime import datetime

    import numpy as np

    from kinetrack.bench.read import cwa_blocks, cwa_header

    rng = np.random.default_rng(0)
    start = (datetime(2026, 3, 28, 0, 0) - datetime(1970, 1, 1)).total_seconds()
    parts = [cwa_header()]
    for k in range(3 * 24 * 2):
        n = 400
        acc = np.column_stack([rng.normal(0, 0.3, n), rng.normal(0, 0.3, n), 9.81 + rng.normal(0, 0.3, n)])
        parts.append(cwa_blocks(start + k * 1800.0, 10 * k, acc, rng.normal(0, 0.05, (n, 3))))
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "p1.cwa").write_bytes(b"".join(parts))
    settings = parse_settings({"session": {"tz": "Europe/Berlin", "with_falls": False}, "output": {"html": False}})
    res = run_batch(tmp_path / "d", tmp_path / "o", settings, workers=1, quiet=True)
    assert res["rows"][0]["status"] == "ok"
    days = pd.read_csv(tmp_path / "o" / "study" / "person_days.csv")
    assert list(days["date"]) == ["2026-03-28", "2026-03-29", "2026-03-30", "2026-03-31"]
    assert list(days["day_length_h"]) == [24.0, 23.0, 24.0, 24.0]


def test_batch_sessions_skip_the_position_baseline_and_keep_everything_else():
    """The batch worker's Session runs without the per-sample position baseline
    (SessionSettings(position=False)): same orientation, rest and analysis, NaN position, and a
    state that resumes to the same result."""
    from kinetrack.present.sources import from_scenario
    from kinetrack.session import Session, SessionSettings

    src = from_scenario("walking", device="modern-imu", seed=3)
    t, a, g = src.time_s, src.acc_m_s2, src.gyr_rad_s

    def run(position: bool, split: bool = False):
        s = Session("modern-imu", SessionSettings(position=position, with_falls=False, startup=False))
        outs = []
        half = len(t) // 2
        outs.append(s.feed_samples(t[:half], a[:half], g[:half]))
        if split:
            s = Session.from_state(s.get_state())
        outs.append(s.feed_samples(t[half:], a[half:], g[half:]))
        outs.append(s.finish())
        tr = [o.tracks for o in outs if o.tracks is not None and len(o.tracks)]
        return np.concatenate([x.quat for x in tr]), np.concatenate([x.pos_m for x in tr]), tr[0].method

    q1, p1, m1 = run(True)
    q0, p0, m0 = run(False)
    qr, pr, _ = run(False, split=True)
    np.testing.assert_array_equal(q0, q1)
    np.testing.assert_array_equal(qr, q0)
    assert np.isfinite(p1).all() and np.isnan(p0).all() and np.isnan(pr).all()
    assert m0["position"] == "none" and m1["position"] != "none"
