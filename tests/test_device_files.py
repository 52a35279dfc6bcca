"""Device-file readers against the independent decodings in
`shared/data/device-files/<file>.reference.json`: sample counts exactly, values to the file's
resolution, times to 1 ms, per-axis means over all samples. Which reference each file follows
(and why) is in docs/device-files.md; in short the primary reader of the reference, except the
Matrix file with gyroscope where samples are spread over their own packet span."""

from __future__ import annotations

import json
import os
import shutil
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pytest

from kinetrack import timebase
from kinetrack.errors import FormatError, KinetrackError
from kinetrack.io.devices import ColumnMap, UnknownFormatError, detect_format, open_device_file

DATA = Path(os.environ.get("KINETRACK_DATA", "/work/shared/data")) / "device-files"
G = timebase.GRAVITY_M_S2

if not DATA.is_dir():
    pytest.skip(f"device files not found at {DATA}", allow_module_level=True)

# file → (format, resolution in g (one count), gyro resolution in deg/s or None)
FILES = {
    "ax3_sample.cwa": ("cwa", 1 / 256, None),
    "ax6_sample.cwa": ("cwa", 1 / 2048, 2000 / 32768),
    "ax6_testfile.cwa": ("cwa", 1 / 2048, 250 / 32768),
    "geneactiv.bin": ("geneactiv", 0.004, None),
    "GENEActiv_testfile.bin": ("geneactiv", 0.004, None),
    "gnactv_sample.bin": ("geneactiv", 0.004, None),
    "actigraph.gt3x": ("gt3x", 1 / 256, None),
    "ISM_Disabled.gt3x": ("gt3x", 1 / 256, None),
    "neo.gt3x": ("gt3x", 1 / 341, None),
    "small.gt3x": ("gt3x", 1 / 256, None),
    "neo.csv": ("actilife_csv", 0.001, None),
    "mtx_100Hz_acc_HR_temp.BIN": ("matrix", 8 / 32767, None),
    "mtx_12.5Hz_acc.BIN": ("matrix", 8 / 32767, None),
    "mtx_12.5Hz_acc_gyro.BIN": ("matrix", 8 / 32767, 2000 / 32767),
    "mtx_25Hz_acc_HR.BIN": ("matrix", 8 / 32767, None),
    "mtx_corrupted.bin": ("matrix", 8 / 32767, None),
}
#: Matrix with gyroscope: the reference (bin2csv.py) places samples on a grid of the
#: heart-rate count (2726 rows for 1460 samples) truncated to ms; kinetrack spreads them over
#: their own count, so times differ by up to one heart-rate grid step (114 s / 2726).
TIME_TOL_NS = {"mtx_12.5Hz_acc_gyro.BIN": 114e9 / 2726}


def reference(name: str) -> tuple[dict, dict]:
    ref = json.loads((DATA / f"{name}.reference.json").read_text())
    if "consensus" not in ref:  # neo.csv: one reader (the export itself)
        entry = ref["per_reader"][0]
        ref["consensus"] = {"sample_count": entry["sample_count"], "primary_reader": entry["reader"]}
        return ref, entry
    primary = ref["consensus"]["primary_reader"]
    entry = next(r for r in ref["per_reader"] if r["reader"] == primary)
    return ref, entry


_cache: dict[str, tuple] = {}


def decoded(name: str):
    if name not in _cache:
        rec = open_device_file(DATA / name)
        _cache[name] = (rec, rec.read_all())
    return _cache[name]


def _rows(samples: list[dict], keys: tuple[str, ...]) -> np.ndarray:
    return np.array([[s[k] for k in keys] for s in samples])


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n == "small.gt3x" else n for n in sorted(FILES)]
)
def test_counts_values_and_times_match_the_reference(name):
    fmt, res_g, res_dps = FILES[name]
    ref, entry = reference(name)
    assert detect_format(DATA / name) == fmt
    rec, c = decoded(name)
    n = len(c.time_s)
    assert n == ref["consensus"]["sample_count"] == entry["sample_count"]
    clock_ns = c.extra["time_ns"]
    tol_ns = TIME_TOL_NS.get(name, 1e6)
    acc_g = c.acc_m_s2 / G
    for part, sl in (("first5", slice(0, 5)), ("last5", slice(n - 5, n))):
        want = entry[part]
        t_ref = np.array([s["t_unix_ns"] for s in want], dtype=np.int64)
        assert np.abs(clock_ns[sl] - t_ref).max() <= tol_ns, part
        assert np.abs(acc_g[sl] - _rows(want, ("ax", "ay", "az"))).max() <= res_g / 2, part
        if res_dps is not None:
            gyr = np.degrees(c.gyr_rad_s[sl])
            assert np.abs(gyr - _rows(want, ("gx", "gy", "gz"))).max() <= res_dps / 2, part
    for i, axis in enumerate("xyz"):
        stats = entry["accel_g"][axis]
        assert acc_g[:, i].mean() == pytest.approx(stats["mean"], abs=1e-6)
        assert acc_g[:, i].min() == pytest.approx(stats["min"], abs=res_g / 2)
        assert acc_g[:, i].max() == pytest.approx(stats["max"], abs=res_g / 2)
        if res_dps is not None:
            g = entry["gyro_dps"][axis]
            assert np.degrees(c.gyr_rad_s[:, i]).mean() == pytest.approx(g["mean"], abs=1e-4)
    if res_dps is None:
        assert c.gyr_rad_s is None
    assert np.all(np.diff(c.time_s) > 0)


@pytest.mark.parametrize(
    "name, offset_h",
    [("actigraph.gt3x", -5), ("neo.gt3x", -6), ("gnactv_sample.bin", -4), ("GENEActiv_testfile.bin", 1)],
)
def test_the_device_offset_places_the_first_sample_in_utc(name, offset_h):
    ref, entry = reference(name)
    rec, _ = decoded(name)
    local = datetime.fromisoformat(entry["start_time_with_offset"][:26] + entry["start_time_with_offset"][-6:])
    assert rec.meta.start_utc == local.astimezone(timezone.utc)
    assert rec.meta.utc_offset_s == offset_h * 3600
    assert rec.meta.zone_source == "device"


@pytest.mark.slow
def test_idle_sleep_is_filled_and_marked_like_pygt3x():
    ref, _ = reference("small.gt3x")
    rec, c = decoded("small.gt3x")
    filled = c.extra["filled"]
    assert int((~filled).sum()) == ref["consensus"]["stored_sample_count"] == 810270
    assert int(filled.sum()) == ref["consensus"]["pygt3x_idle_sleep_fill_samples"]
    # A filled stretch repeats the last measured sample.
    k = int(np.flatnonzero(filled)[0])
    assert np.array_equal(c.acc_m_s2[k], c.acc_m_s2[k - 1]) and not filled[k - 1]
    assert rec.issues == []  # the zero padding at the end of log.bin is not damage


def test_corrupt_matrix_packet_is_named_and_the_rest_is_read():
    rec, c = decoded("mtx_corrupted.bin")
    assert len(rec.issues) == 1
    msg = rec.issues[0]["message"]
    assert msg.startswith("packet 1 at byte 524: CRC-32 fails") and "6144 samples are dropped" in msg
    good, cg = decoded("mtx_100Hz_acc_HR_temp.BIN")
    # Everything after the bad packet equals the intact copy of the same recording.
    assert np.array_equal(c.acc_m_s2, cg.acc_m_s2[6144:])


def test_truncated_geneactiv_keeps_every_whole_sample_and_says_where_it_ends():
    rec, c = decoded("GENEActiv_testfile.bin")
    msgs = [i["message"] for i in rec.issues]
    assert any("page 16" in m and "231 of 300" in m for m in msgs)
    assert any("declares 222048 pages" in m for m in msgs)
    assert len(c.time_s) == 16 * 300 + 231


def test_cwa_header_metadata_and_damaged_blocks(tmp_path):
    rec, c = decoded("ax6_testfile.cwa")
    assert rec.meta.serial == "6011834" and rec.meta.rate_hz == 100 and rec.meta.range_g == 16
    assert rec.meta.zone_source == "assumed" and rec.meta.tz == "UTC"
    assert c.extra["temperature_c"].shape == c.time_s.shape
    raw = bytearray((DATA / "ax3_sample.cwa").read_bytes())
    raw[1024 + 512 * 10 + 100] ^= 0xFF  # block 10: checksum fails
    del raw[1024 + 512 * 20 : 1024 + 512 * 22]  # blocks 20, 21 gone: sequence jump
    p = tmp_path / "damaged.dat"  # content, not extension, decides
    p.write_bytes(bytes(raw))
    r = open_device_file(p, tz="Europe/London")
    got = r.read_all()
    msgs = [i["message"] for i in r.issues]
    assert any(m.startswith("block 10 at byte 6144: checksum fails") for m in msgs)
    assert len(msgs) == 2
    assert any("sequence jumps from 19 to 22; 2 blocks are missing" in m for m in msgs)
    assert len(got.time_s) == 58800 - 3 * 120
    assert r.meta.zone_source == "argument"
    # 2020-02-12 09:03 in London is UTC+0 in winter.
    assert r.meta.start_utc.isoformat().startswith("2020-02-12T09:03:37.48")


def test_chunks_are_bounded_and_concatenate_to_the_whole():
    rec, whole = decoded("ax3_sample.cwa")
    parts = list(rec.iter_chunks(max_samples=7000))
    assert max(len(p.time_s) for p in parts) == 7000
    assert np.array_equal(np.concatenate([p.time_s for p in parts]), whole.time_s)
    assert np.array_equal(np.concatenate([p.acc_m_s2 for p in parts]), whole.acc_m_s2)
    df = rec.to_pandas()
    assert len(df) == len(whole.time_s) and str(df.index.tz) == "UTC"
    assert df.attrs["units"]["acc_x_m_s2"] == "m/s²" and df.attrs["meta"]["serial"] == "51888"
    t, a, g = rec.arrays()
    assert np.array_equal(t, whole.time_s) and g is None


@pytest.mark.parametrize(
    "name",
    ["ax6_testfile.cwa", "geneactiv.bin", "GENEActiv_testfile.bin", "actigraph.gt3x", "neo.gt3x", "mtx_corrupted.bin"],
)
def test_the_first_read_goes_on_from_the_open_and_equals_a_later_one(name):
    """Opening decodes the start of the file to find the first sample, and the first
    `iter_chunks` goes on from those pieces (and, for .gt3x, from the archive opened for
    info.txt) instead of decoding them again: it must give exactly what a later read gives,
    damaged units included, in arrays of its own (units are converted in place)."""
    rec = open_device_file(DATA / name)
    first = rec.read_all()
    first_issues = list(rec.issues)
    again = rec.read_all()
    assert rec.issues == first_issues
    assert np.array_equal(first.time_s, again.time_s) and np.array_equal(first.acc_m_s2, again.acc_m_s2)
    assert (first.gyr_rad_s is None) == (again.gyr_rad_s is None)
    if first.gyr_rad_s is not None:
        assert np.array_equal(first.gyr_rad_s, again.gyr_rad_s)
    assert first.extra.keys() == again.extra.keys()
    assert all(np.array_equal(first.extra[k], again.extra[k]) for k in first.extra)
    assert not np.shares_memory(first.acc_m_s2, again.acc_m_s2)
    assert first.time_s[0] == 0.0 and np.all(np.diff(first.time_s) > 0)


def test_unknown_content_is_refused_naming_what_was_looked_for(tmp_path):
    p = tmp_path / "mystery.cwa"
    p.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(UnknownFormatError, match="not a format kinetrack reads.*Axivity"):
        open_device_file(p)
    csv = tmp_path / "x.csv"
    csv.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(FormatError, match="needs a column map"):
        open_device_file(csv)


def test_generic_csv_and_parquet_through_a_column_map(tmp_path):
    import pandas as pd

    n = 500
    t = pd.date_range("2026-03-29 00:59:58", periods=n, freq="10ms")  # across the CET→CEST change at 01:00 UTC
    acc = np.column_stack([np.full(n, 0.0), np.full(n, 0.5), np.full(n, 1.0)])
    df = pd.DataFrame({"ts": t.strftime("%Y-%m-%dT%H:%M:%S.%f"), "x": acc[:, 0], "y": acc[:, 1], "z": acc[:, 2]})
    df.to_csv(tmp_path / "naive.csv", index=False)
    with pytest.raises(timebase.ZoneError, match="naive"):
        open_device_file(tmp_path / "naive.csv", columns={"acc": ["x", "y", "z"], "time": "ts"})
    rec = open_device_file(tmp_path / "naive.csv", columns={"acc": ["x", "y", "z"], "time": "ts", "tz": "UTC"})
    c = rec.read_all()
    assert np.allclose(c.acc_m_s2 / G, acc)
    assert rec.meta.start_utc == datetime(2026, 3, 29, 0, 59, 58, tzinfo=timezone.utc)
    assert np.allclose(np.diff(c.time_s), 0.01)
    # Epoch milliseconds in Parquet, in m/s², patient in Berlin.
    ms = (t.tz_localize("UTC").asi8 // 1_000_000).astype(np.int64)
    pd.DataFrame({"t": ms, "ax": acc[:, 0] * G, "ay": acc[:, 1] * G, "az": acc[:, 2] * G}).to_parquet(
        tmp_path / "e.parquet"
    )
    rec = open_device_file(
        tmp_path / "e.parquet",
        tz="Europe/Berlin",
        columns=ColumnMap(acc=("ax", "ay", "az"), acc_unit="m/s2", time="t", time_format="epoch_ms"),
    )
    assert rec.meta.format == "parquet" and rec.meta.tz == "Europe/Berlin"
    assert rec.meta.start_utc == datetime(2026, 3, 29, 0, 59, 58, tzinfo=timezone.utc)
    assert np.allclose(rec.read_all().acc_m_s2, acc * G)
    with pytest.raises(KinetrackError, match="unknown column-map keys"):
        ColumnMap.from_dict({"acc": ["x", "y", "z"], "units": "g"})


def test_actilife_csv_equals_its_gt3x(tmp_path):
    _, csv = decoded("neo.csv")
    _, g3 = decoded("neo.gt3x")
    assert np.abs(csv.acc_m_s2 - g3.acc_m_s2).max() / G <= 0.0005 + 1e-9  # ActiLife rounds to 3 decimals
    shutil.copy(DATA / "neo.csv", tmp_path / "renamed.bin")
    assert detect_format(tmp_path / "renamed.bin") == "actilife_csv"


def test_a_written_ax6_file_decodes_to_what_was_written(tmp_path):
    """Closed loop through the benchmark's AX6 writer: 2.5 MB (several 1 MiB reads, blocks cut
    across reads), fractional block timestamps; times to the fraction's 1/32768 s, values to half
    a count, the local start placed in the given zone across the London DST change."""
    from kinetrack.bench.read import cwa_blocks, cwa_header

    rng = np.random.default_rng(3)
    n = 200_000
    acc = rng.normal(0.0, 4.0, (n, 3))
    gyr = rng.normal(0.0, 2.0, (n, 3))
    t0 = datetime(2026, 3, 29, 0, 30, 0, 250000).timestamp() - datetime(1970, 1, 1).timestamp()  # naive local
    p = tmp_path / "week.cwa"
    p.write_bytes(cwa_header() + cwa_blocks(t0, 0, acc, gyr))
    rec = open_device_file(p, tz="Europe/London")
    parts = list(rec.iter_chunks(max_samples=33_333))
    t = np.concatenate([c.time_s for c in parts])
    a = np.concatenate([c.acc_m_s2 for c in parts])
    g = np.concatenate([c.gyr_rad_s for c in parts])
    assert len(t) == n and rec.issues == []
    assert np.abs(t - np.arange(n) / 100.0).max() < 1 / 32768 + 1e-9
    assert np.abs(a - acc).max() <= G / 2048 / 2 + 1e-12
    assert np.abs(g - gyr).max() <= np.radians(2000 / 32768) / 2 + 1e-12
    # 00:30 local on 29 March 2026 in London is still GMT (clocks go forward at 01:00).
    assert rec.meta.start_utc == datetime(2026, 3, 29, 0, 30, 0, 250000, tzinfo=timezone.utc)
    assert rec.meta.has_gyro and rec.meta.device == "Axivity AX6"
