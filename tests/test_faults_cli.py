"""Fault injection against the CLI, in process: bit flips, truncations and appended garbage in
raw.bin and samples.parquet (both wire formats, finalised and crashed recordings), outputs that
name an input, malformed meta.json / events.jsonl and out-of-range options. Each case asserts the
exit status, a one-line message, no traceback, and that nothing on disk before is lost; each is
counted in the suite's tally (tests/faults_tally.py, docs/reliability.md)."""

from __future__ import annotations

import json
import random
import shutil

import numpy as np
import pyarrow.parquet as pq
import pytest

from faults_tally import classify_error, invoke, record

FORMATS = {"thesis22": "thesis-nelson2005", "imu28": "modern-imu"}
CASES_PER_FORMAT = 6


def encoded(fmt: str) -> bytes:
    from kinetrack import _core, wire_imu
    from kinetrack.sim import simulate

    if fmt == "thesis22":
        s = simulate("four-rotations", device=FORMATS[fmt], seed=3)
        return _core.encode_thesis(np.asarray(s.ticks), np.asarray(s.data))
    s = simulate("walking", FORMATS[fmt], seed=2, ideal=True, scenario_options=dict(walk_s=20.0))
    return wire_imu.encode(np.asarray(s.ticks), np.zeros(len(s.ticks), int), np.asarray(s.words))


def write(path, fmt: str, data: bytes, finalise: bool = True) -> None:
    from kinetrack.calibrate import load_profile
    from kinetrack.io.recording_writer import RecordingWriter

    w = RecordingWriter(path, load_profile(FORMATS[fmt]), port="test://faults", placement="lower_back")
    for i in range(0, len(data), 4096):
        w.write(data[i : i + 4096])
    if finalise:
        w.finalise()
    else:
        w.tick(force=True)  # the bytes are on disk; the process "crashes" here


@pytest.fixture(scope="module", params=list(FORMATS))
def clean(request, tmp_path_factory):
    """A processed clean recording of each format: (format, dir, its raw bytes, tracks, QC)."""
    fmt = request.param
    path = tmp_path_factory.mktemp(fmt) / "rec"
    data = encoded(fmt)
    write(path, fmt, data)
    rc, err, exc = invoke("process", path)
    assert rc == 0 and exc is None, err
    return fmt, path, data, pq.read_table(path / "tracks.parquet"), json.loads((path / "qc.json").read_text())


def copy(clean, tmp_path):
    dst = tmp_path / "rec"
    shutil.copytree(clean[1], dst)
    for name in ("tracks.parquet", "qc.json", "outputs.json"):
        (dst / name).unlink(missing_ok=True)
    return dst


def outcome_of_process(category: str, rec, clean, raw_before: bytes, note: str = "") -> str:
    """Run `process` on a damaged recording and classify what it did."""
    rc, err, exc = invoke("process", rec)
    if (rec / "raw.bin").read_bytes() != raw_before:
        outcome = "data_lost"
    elif rc != 0 or exc is not None:
        outcome = classify_error(rc, err, exc)
    else:
        qc = json.loads((rec / "qc.json").read_text())
        finalised = json.loads((rec / "meta.json").read_text()).get("finalised")
        damage = (
            qc.get("integrity", {}).get("status") == "damaged"
            or qc.get("decoder") != clean[4].get("decoder")
            or (finalised and not str(qc.get("samples_source", "")).startswith("samples"))
        )
        same = pq.read_table(rec / "tracks.parquet").equals(clean[3])
        outcome = "damage_reported" if damage else ("handled" if same else "silent_wrong")
    record(category, outcome, note or err.strip()[:120])
    return outcome


def flipped(data: bytes, rnd: random.Random) -> bytes:
    b = bytearray(data)
    at, bit = rnd.randrange(len(b)), rnd.randrange(8)
    b[at] ^= 1 << bit
    flipped.last = f"byte {at} bit {bit}"
    return bytes(b)


@pytest.mark.parametrize("finalised", [True, False], ids=["finalised", "crashed"])
def test_wire_bit_flips_cost_samples_never_the_recording(clean, tmp_path, finalised):
    """A bit flipped on the wire (before the recorder): only the format can see it. The CRC
    format (imu28) never changes a value silently; the thesis format can (no checksum)."""
    fmt, _, data, *_ = clean
    rnd = random.Random(f"{fmt}-{finalised}")
    state = "finalised" if finalised else "crashed, no manifest"
    for k in range(CASES_PER_FORMAT):
        rec = tmp_path / f"r{k}"
        bad = flipped(data, rnd)
        write(rec, fmt, bad, finalise=finalised)
        outcome = outcome_of_process(f"wire bit flip ({fmt}, {state})", rec, clean, bad, flipped.last)
        assert outcome not in ("traceback", "hang", "data_lost", "clear_error"), outcome
        if fmt == "imu28":
            assert outcome != "silent_wrong"


def test_disk_bit_flips_in_raw_are_reported(clean, tmp_path):
    """A bit flipped in raw.bin after finalise: the manifest sees every changed byte."""
    fmt, _, data, *_ = clean
    rnd = random.Random(f"{fmt}-disk")
    for k in range(CASES_PER_FORMAT):
        rec = tmp_path / f"r{k}"
        shutil.copytree(clean[1], rec)
        for name in ("tracks.parquet", "qc.json", "outputs.json"):
            (rec / name).unlink(missing_ok=True)
        bad = flipped(data, rnd)
        (rec / "raw.bin").write_bytes(bad)
        outcome = outcome_of_process(f"raw.bin bit flip on disk ({fmt}, finalised)", rec, clean, bad)
        assert outcome == "damage_reported", outcome
        rc, err, exc = invoke("decode", rec)  # decode says so too
        assert rc == 0 and "raw.bin DIFFERS from its manifest" in err and "sha256" in err, (err, exc)


def test_raw_appended_garbage_is_reported(clean, tmp_path):
    fmt = clean[0]
    rec = copy(clean, tmp_path)
    with open(rec / "raw.bin", "ab") as f:
        f.write(bytes(random.Random(1).randrange(256) for _ in range(333)))
    before = (rec / "raw.bin").read_bytes()
    assert outcome_of_process(f"raw.bin appended garbage ({fmt})", rec, clean, before) == "damage_reported"
    qc = json.loads((rec / "qc.json").read_text())
    assert qc["decoder"]["bytes_after_finalise"] == 333 and qc["decoder"]["bytes_skipped"] >= 300


def _truncated_outcome(cmd: str, rec, out, cut: bytes) -> str:
    """`process`, `report` or `plot` on a recording whose raw.bin was cut: it must succeed and
    say so (qc.json / analysis.json `truncated`, or plot's warning line)."""
    argv = {
        "process": ("process", rec),
        "report": ("report", rec, "-o", out),
        "plot": ("plot", rec, "--figure", "6-1", "-o", out),
    }
    rc, err, exc = invoke(*argv[cmd])
    if (rec / "raw.bin").read_bytes() != cut:
        return "data_lost"
    if rc != 0 or exc is not None:
        return classify_error(rc, err, exc)
    if cmd == "plot":
        return "damage_reported" if "truncated" in err else "silent_wrong"
    qc = (
        json.loads((rec / "qc.json").read_text())
        if cmd == "process"
        else json.loads((out / "analysis.json").read_text())["qc"]
    )
    cutqc = qc.get("truncated") or {}
    return (
        "damage_reported"
        if cutqc.get("raw_bytes") == len(cut) and cutqc.get("missing_bytes", 0) > 0
        else "silent_wrong"
    )


@pytest.mark.parametrize("finalised", [True, False], ids=["finalised", "crashed"])
def test_raw_truncations_cost_samples_never_the_recording(clean, tmp_path, finalised):
    """raw.bin cut short (mid-frame, at random points): process, report and plot succeed on
    what is left and report the loss; decode refuses to rebuild samples.parquet from fewer
    bytes (the table may hold more than is left). Finalised: the verified samples.parquet still
    holds every sample, so the tracks equal the undamaged ones."""
    fmt, _, data, *_ = clean
    rnd = random.Random(f"{fmt}-cut-{finalised}")
    state = "finalised" if finalised else "crashed, no manifest"
    for k in range(3):
        rec = tmp_path / f"r{k}"
        if finalised:
            shutil.copytree(clean[1], rec)
            for name in ("tracks.parquet", "qc.json", "outputs.json"):
                (rec / name).unlink(missing_ok=True)
        else:
            write(rec, fmt, data, finalise=False)
        at = rnd.randrange(len(data) // 4, len(data) - 1)
        at -= 0 if at % (22 if fmt == "thesis22" else 28) else 1  # mid-frame
        cut = data[:at]
        (rec / "raw.bin").write_bytes(cut)
        for cmd in ("process", "report", "plot"):
            outcome = _truncated_outcome(cmd, rec, tmp_path / f"{cmd}{k}", cut)
            record(f"raw.bin truncated ({fmt}, {state}): {cmd}", outcome, f"cut at byte {at} of {len(data)}")
            assert outcome == "damage_reported", (cmd, outcome)
        if finalised:
            assert pq.read_table(rec / "tracks.parquet").equals(clean[3])  # every sample still there
        before = {n: (rec / n).read_bytes() for n in ("raw.bin", "meta.json", "samples.parquet") if (rec / n).exists()}
        rc, err, exc = invoke("decode", rec)
        outcome = classify_error(rc, err, exc)
        if any((rec / n).read_bytes() != b for n, b in before.items()):
            outcome = "data_lost"
        record(f"raw.bin truncated ({fmt}, {state}): decode", outcome, err.strip()[:120])
        assert outcome == "clear_error" and "truncated" in err, (err, exc)


def test_samples_parquet_damage_costs_nothing(clean, tmp_path):
    fmt = clean[0]
    rnd = random.Random(fmt + "pq")
    src = (clean[1] / "samples.parquet").read_bytes()
    for k in range(CASES_PER_FORMAT):
        rec = tmp_path / f"r{k}"
        shutil.copytree(clean[1], rec)
        for name in ("tracks.parquet", "qc.json", "outputs.json"):
            (rec / name).unlink(missing_ok=True)
        bad = flipped(src, rnd) if k % 2 == 0 else src[: rnd.randrange(len(src))]
        (rec / "samples.parquet").write_bytes(bad)
        kind = "bit flip" if k % 2 == 0 else "truncated"
        outcome = outcome_of_process(f"samples.parquet {kind} ({fmt})", rec, clean, clean[2])
        assert outcome == "damage_reported", outcome
        assert pq.read_table(rec / "tracks.parquet").equals(clean[3])  # same tracks as undamaged


def test_outputs_never_overwrite_a_recordings_files(clean, tmp_path):
    rec = copy(clean, tmp_path)
    before = {n: (rec / n).read_bytes() for n in ("raw.bin", "meta.json", "events.jsonl", "manifest.json")}
    cases = [("decode", rec, "-o", rec / n) for n in before]
    cases += [("calibrate", "startup", rec, "-o", rec / "raw.bin"), ("plot", rec, "-o", rec / "raw.bin")]
    for argv in cases:
        rc, err, exc = invoke(*argv)
        outcome = classify_error(rc, err, exc)
        if any((rec / n).read_bytes() != b for n, b in before.items()):
            outcome = "data_lost"
        record("output names an input file", outcome, err.strip()[:120])
        assert outcome == "clear_error", (argv, err, exc)


BAD_META = [
    ("finalised", "yes"),
    ("raw_bytes", -5),
    ("raw_bytes", "12"),
    ("samples", {"rows": "many"}),
    ("placement", 7),
    ("profile", 3),
    ("qc", []),
]
BAD_EVENTS = [b"[1, 2]\n", b'{"event": "rx", "offset": "a", "length": 3}\n', b'{"no_event": 1}\n', b"not json\n"]


def test_malformed_meta_and_events_are_one_line(clean, tmp_path):
    for i, (field, value) in enumerate(BAD_META):
        rec = tmp_path / f"m{i}"
        shutil.copytree(clean[1], rec)
        meta = json.loads((rec / "meta.json").read_text())
        meta[field] = value
        (rec / "meta.json").write_text(json.dumps(meta))
        for cmd in ("decode", "process"):
            rc, err, exc = invoke(cmd, rec)
            record("meta.json malformed field", classify_error(rc, err, exc), err.strip()[:120])
            assert classify_error(rc, err, exc) == "clear_error" and field in err, (field, err, exc)
    for i, line in enumerate(BAD_EVENTS):
        rec = tmp_path / f"e{i}"
        shutil.copytree(clean[1], rec)
        with open(rec / "events.jsonl", "r+b") as f:
            f.seek(0)
            lines = f.read().split(b"\n")
            f.seek(0)
            f.truncate()
            f.write(b"\n".join([lines[0], line.rstrip(b"\n"), *lines[1:]]))
        rc, err, exc = invoke("process", rec)
        record("events.jsonl malformed line", classify_error(rc, err, exc), err.strip()[:120])
        assert classify_error(rc, err, exc) == "clear_error" and "line 2" in err, (line, err, exc)


BAD_OPTIONS = [
    ("report", "--simulate-patient", "1", "--day-fraction", "0", "-o", "{out}"),
    ("report", "--simulate-patient", "1", "--day-fraction", "-1", "-o", "{out}"),
    ("report", "--simulate-patient", "1", "--day-fraction", "nan", "-o", "{out}"),
    ("report", "--simulate-patient", "1", "--day-fraction", "inf", "-o", "{out}"),
    ("report", "--simulate-patient", "1", "--seed", "-1", "-o", "{out}"),
    ("report", "--simulate-patient", "0", "-o", "{out}"),
    ("report", "--simulate-patient", "2", "--fall-day", "5", "-o", "{out}"),
    ("report", "{rec}", "--simulate-patient", "1", "-o", "{out}"),
    ("report", "--simulate-patient", "1", "-o", "{file}"),
    ("plot", "--scenario", "walking", "--seed", "-1", "-o", "{out}"),
    ("plot", "--scenario", "walking", "-o", "{file}"),
    ("emulate", "--scenario", "walking", "--speed", "0"),
    ("emulate", "--scenario", "walking", "--seed", "-3"),
    ("emulate", "--scenario", "walking", "--duration", "nan"),
    ("emulate", "--scenario", "walking", "--truth", "{file}"),
    ("demo", "-o", "{file}"),
    ("record", "--port", "/dev/null", "--placement", "elbow", "-o", "{out}"),
    ("calibrate", "startup", "{file}", "-o", "{out}/p.json"),
    ("decode", "{rec}", "-o", "{out}/missing/x.parquet"),
]


def test_bad_options_are_one_line_exit_2(clean, tmp_path):
    if clean[0] != "thesis22":
        pytest.skip("options do not depend on the wire format")
    a_file = tmp_path / "a-file.npz"
    a_file.write_bytes(b"PK\x03\x04 not really a zip")
    for argv in BAD_OPTIONS:
        argv = [a.format(out=tmp_path / "out", file=a_file, rec=clean[1]) for a in argv]
        rc, err, exc = invoke(*argv)
        outcome = classify_error(rc, err, exc)
        record("out-of-range or conflicting option", outcome, " ".join(argv[:3]) + ": " + err.strip()[:100])
        assert outcome == "clear_error", (argv, rc, err, exc)


@pytest.mark.parametrize(
    "acc",
    [[np.nan, 0, 9.8], [np.inf, 0, 0], [0, 0, 0], [1e300, 0, 0]],
    ids=["nan", "inf", "zero", "1e300"],
)
def test_public_api_refuses_impossible_values(acc):
    from kinetrack import _core

    try:
        _core.quat_from_gravity(np.array([acc], dtype=float))
        outcome = "silent_wrong"
    except ValueError:
        outcome = "clear_error"
    record("public API impossible value", outcome)
    assert outcome == "clear_error"


def test_damaged_ticks_cost_samples_not_the_recording(clean, tmp_path):
    """The reproduction of issue 17: single flipped tick bits in a thesis22 stream made process,
    report and plot refuse the whole recording ("time goes backwards"). Now they succeed and the
    QC counts the damage."""
    fmt, _, data, *_ = clean
    if fmt != "thesis22":
        pytest.skip("imu28 frames with a damaged timestamp fail their CRC")
    rnd = random.Random("ticks")
    n = len(data) // 22
    for k in range(3):
        b = bytearray(data)
        first, second = rnd.sample(range(20, n - 20), 2)
        b[22 * first] ^= 0x80  # tick bit 15: read alone, a step of ~64 s, then back again
        b[22 * second + rnd.randrange(2)] ^= 1 << rnd.randrange(8)  # any tick bit
        rec = tmp_path / f"r{k}"
        write(rec, fmt, bytes(b))
        for argv in (
            ("process", rec),
            ("plot", rec, "--figure", "6-1", "-o", tmp_path / f"p{k}"),
            ("report", rec, "-o", tmp_path / f"rep{k}"),
        ):
            rc, err, exc = invoke(*argv)
            if rc == 0 and exc is None:
                if argv[0] == "plot":
                    outcome = "damage_reported" if "damaged bytes" in err else "silent_wrong"
                else:
                    qc_file = rec / "qc.json" if argv[0] == "process" else tmp_path / f"rep{k}" / "analysis.json"
                    qc = json.loads(qc_file.read_text())
                    dec = (qc if argv[0] == "process" else qc["qc"])["decoder"]
                    moved = {k: v for k, v in dec.items() if v != clean[4]["decoder"].get(k)}
                    outcome = "damage_reported" if set(moved) - {"bytes_in"} else "silent_wrong"
            else:
                outcome = classify_error(rc, err, exc)
            record(f"damaged ticks ({fmt}): {argv[0]}", outcome, err.strip()[:120])
            assert rc == 0 and exc is None, (argv, err, exc)
