"""Fault injection with real processes: a full disk (RLIMIT_FSIZE in the child), kill -9 at
random points of `record`, `process`, `report` and `demo`, two runs at once, and an unwritable
output folder (the CLI run as user nobody). Each case asserts exit status, a one-line message,
no traceback, previous outputs intact or new outputs complete (their manifest verifies), no
orphan processes and nothing lost that was on disk before; each is counted in the tally."""

from __future__ import annotations

import json
import os
import random
import resource
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from faults_tally import classify_error, kinetrack_cmd, record, run_sub
from kinetrack.io.atomic import read_outputs_manifest, verify_outputs
from kinetrack.io.lock import folder_lock
from test_faults_cli import encoded, write

ENV = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1", "MPLBACKEND": "Agg"}


@pytest.fixture(scope="module")
def rec(tmp_path_factory):
    """A processed thesis22 recording in a folder anyone may read."""
    base = Path(tmp_path_factory.mktemp("crash"))
    os.chmod(base, 0o755)
    path = base / "rec"
    write(path, "thesis22", encoded("thesis22"))
    rc, err = run_sub("process", path, env=ENV)
    assert rc == 0, err
    return path


def fresh(rec: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "rec"
    shutil.copytree(rec, dst)
    return dst


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")}


def consistent(folder: Path, names=None) -> bool:
    """Every output the folder's manifest lists verifies (previous or new set, never a mix)."""
    try:
        names = names or list(read_outputs_manifest(folder)["files"])
        verify_outputs(folder, names)
    except Exception:
        return False
    return True


def fsize_limit(n_bytes: int):
    def preexec():
        resource.setrlimit(resource.RLIMIT_FSIZE, (n_bytes, n_bytes))

    return preexec


def test_full_disk_is_one_line_and_keeps_previous_outputs(rec, tmp_path):
    r = fresh(rec, tmp_path)
    before = snapshot(r)
    out = tmp_path / "out"
    out.mkdir()
    cases = [
        ("decode", r, "-o", out / "samples.parquet"),
        ("decode", r),
        ("process", r),
        ("report", r, "-o", out),
    ]
    for argv in cases:
        for limit in (4096, 30000):
            rc, err = run_sub(*argv, preexec=fsize_limit(limit), env=ENV)
            outcome = classify_error(rc, err)
            after = snapshot(r)
            if after.get("raw.bin") != before["raw.bin"] or not consistent(r, ["tracks.parquet", "qc.json"]):
                outcome = "data_lost"
            record("full disk (RLIMIT_FSIZE)", outcome, f"{argv[0]}: {err.strip()[:120]}")
            assert outcome == "clear_error", (argv, limit, err)
            assert "file size limit" in err or "disk is full" in err, err
            assert after == before  # the recording, its tracks and QC are exactly as before
    assert not list(out.glob("*.parquet"))  # no half-written file left behind


def start(*argv, **kw) -> subprocess.Popen:
    from kinetrack.commands.children import popen

    return popen(kinetrack_cmd(*argv), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=ENV, **kw)


def kill9_at_random(proc: subprocess.Popen, rnd: random.Random, max_s: float) -> None:
    time.sleep(rnd.uniform(0.2, max_s))
    proc.send_signal(signal.SIGKILL)
    proc.wait()


@pytest.mark.slow
def test_kill_9_during_process_leaves_one_consistent_pair(rec, tmp_path):
    r = fresh(rec, tmp_path)
    raw = (r / "raw.bin").read_bytes()
    rnd = random.Random(5)
    for _ in range(4):
        kill9_at_random(start("process", r), rnd, 4.0)
        ok = (r / "raw.bin").read_bytes() == raw and consistent(r, ["tracks.parquet", "qc.json"])
        record("kill -9 during process", "handled" if ok else "data_lost")
        assert ok
    rc, err = run_sub("process", r, env=ENV)  # the next run succeeds and sweeps what was left
    assert rc == 0, err
    assert not [p for p in r.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.slow
def test_kill_9_during_report_leaves_the_previous_or_the_new_report(rec, tmp_path):
    out = tmp_path / "report"
    rc, err = run_sub("report", rec, "-o", out, env=ENV)
    assert rc == 0, err
    rnd = random.Random(6)
    for _ in range(3):
        kill9_at_random(start("report", rec, "-o", out), rnd, 6.0)
        ok = consistent(out) and "report.html" in read_outputs_manifest(out)["files"]
        record("kill -9 during report", "handled" if ok else "data_lost")
        assert ok
    rc, err = run_sub("report", rec, "-o", out, env=ENV)
    assert rc == 0, err
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def emulator(tmp_path: Path, seconds: float):
    link = tmp_path / "port"
    emu = start(
        "emulate", "--scenario", "walking", "--duration", str(seconds), "--speed", "2", "--link", link, "--wait-reader"
    )
    deadline = time.monotonic() + 30
    while not link.exists():
        assert time.monotonic() < deadline and emu.poll() is None, "the emulator did not start"
        time.sleep(0.05)
    return emu, link


@pytest.mark.slow
def test_kill_9_during_record_keeps_every_byte_on_disk(tmp_path):
    from kinetrack import wire

    rnd = random.Random(7)
    for k in range(2):
        (tmp_path / f"e{k}").mkdir()
        emu, link = emulator(tmp_path / f"e{k}", 20.0)
        out = tmp_path / f"rec{k}"
        rec_proc = start("record", "--port", link, "-o", out)
        deadline = time.monotonic() + 30
        while not ((out / "raw.bin").exists() and (out / "raw.bin").stat().st_size):
            assert time.monotonic() < deadline and rec_proc.poll() is None, "the recorder did not start"
            time.sleep(0.05)
        kill9_at_random(rec_proc, rnd, 2.0)
        from kinetrack.commands.children import stop

        stop(emu, 5.0)
        raw = (out / "raw.bin").read_bytes()
        frames, stats = wire.decode(raw)
        rc, err = run_sub("process", out, env=ENV)  # a crashed recording is processed from its bytes
        qc = json.loads((out / "qc.json").read_text()) if rc == 0 else {}
        ok = (
            rc == 0
            and (out / "raw.bin").read_bytes() == raw
            and stats.framing_errors == 0
            and qc.get("decoder", {}).get("frames") == stats.frames > 0
        )
        record("kill -9 during record", "damage_reported" if ok else "data_lost", err.strip()[:120])
        assert ok, (rc, err, stats, qc.get("decoder"))


def processes_mentioning(text: str) -> list[int]:
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and int(d.name) != os.getpid():
            try:
                if text in (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace"):
                    found.append(int(d.name))
            except OSError:
                pass
    return found


@pytest.mark.slow
def test_kill_9_of_demo_leaves_no_orphans_and_a_second_demo_is_refused(tmp_path):
    rnd = random.Random(8)
    for k in range(3):
        out = tmp_path / f"demo{k}"
        before = None
        if k == 2:  # a finished demo first: the killed one must leave it whole (one-unit commit)
            rc, err = run_sub(
                "demo", "-o", out, "--scenario", "walking", "--speed", "16", "--patient-days", "0", env=ENV
            )
            assert rc == 0, err
            listed = read_outputs_manifest(out)["files"]
            before = {n: (out / n).read_bytes() for n in listed}
            assert "recording/raw.bin" in before and "summary.html" in before
        demo = start("demo", "-o", out, "--scenario", "walking", "--speed", "4")
        deadline = time.monotonic() + 30
        while not processes_mentioning(f"{out}/port") and time.monotonic() < deadline:
            time.sleep(0.1)  # the emulator is up
        assert processes_mentioning(f"{out}/port"), "the demo never started its emulator"
        if k == 0:  # a second demo into the same folder, while the first runs
            rc, err = run_sub("demo", "-o", out, "--scenario", "walking", env=ENV, timeout_s=60)
            outcome = classify_error(rc, err)
            record("two demos at once", outcome, err.strip()[:120])
            assert outcome == "clear_error" and "being written by another kinetrack run" in err, err
        time.sleep(rnd.uniform(0.0, 2.0))
        demo.send_signal(signal.SIGKILL)
        demo.wait()
        deadline = time.monotonic() + 10
        while processes_mentioning(str(out)) and time.monotonic() < deadline:
            time.sleep(0.1)
        orphans = processes_mentioning(str(out))
        for pid in orphans:  # do not leave them running if the test fails
            os.kill(pid, signal.SIGKILL)
        intact = True
        if before is not None:
            verify_outputs(out, list(before))  # still exactly the previous demo's bytes
            intact = {n: (out / n).read_bytes() for n in read_outputs_manifest(out)["files"]} == before
        ok = not orphans and intact
        record("kill -9 of demo", "handled" if ok else "data_lost", f"orphans {orphans}, previous demo intact {intact}")
        assert ok, (orphans, intact)


def test_two_runs_at_once_one_waits_or_is_refused(rec, tmp_path):
    r = fresh(rec, tmp_path)
    with folder_lock(r):  # a live writer holds the recording
        for argv in (("process", r), ("decode", r)):
            rc, err = run_sub(*argv, env=ENV)
            outcome = classify_error(rc, err)
            record("two runs at once (same recording)", outcome, err.strip()[:120])
            assert outcome == "clear_error" and f"pid {os.getpid()}" in err, err
    a, b = start("process", r), start("process", r)  # a real race
    results = [(p.wait(timeout=120), p.stderr.read().decode()) for p in (a, b)]
    ok = all(rc == 0 or classify_error(rc, e) == "clear_error" for rc, e in results)
    ok = ok and any(rc == 0 for rc, _ in results) and consistent(r, ["tracks.parquet", "qc.json"])
    record("two runs at once (same recording)", "handled" if ok else "data_lost", str(results)[:150])
    assert ok, results


NO_DAC = ["setpriv", "--bounding-set=-dac_override,-dac_read_search", "--inh-caps=-dac_override,-dac_read_search"]


def test_an_unwritable_output_folder_is_one_line(rec, tmp_path):
    """Folder permissions as a user meets them: root without CAP_DAC_OVERRIDE (setpriv)."""
    if shutil.which("setpriv") is None and os.geteuid() == 0:
        pytest.skip("setpriv (util-linux) is needed to drop root's permission override")
    base = tmp_path / "ro"
    base.mkdir()
    ro_rec = tmp_path / "ro-rec"
    shutil.copytree(rec, ro_rec)
    os.chmod(base, 0o555)
    os.chmod(ro_rec, 0o555)
    before = snapshot(ro_rec)
    prefix = NO_DAC if os.geteuid() == 0 else []
    try:
        cases = (
            ("decode", ro_rec, "-o", base / "x.parquet"),
            ("decode", ro_rec),
            ("process", ro_rec),
            ("report", ro_rec, "-o", base),
        )
        for argv in cases:
            try:
                p = subprocess.run(prefix + kinetrack_cmd(*argv), capture_output=True, text=True, timeout=120, env=ENV)
                rc, err = p.returncode, p.stderr
            except subprocess.TimeoutExpired:
                rc, err = None, "hang"
            outcome = classify_error(rc, err)
            if snapshot(ro_rec) != before:
                outcome = "data_lost"
            record("unwritable output folder", outcome, f"{argv[0]}: {err.strip()[:120]}")
            assert outcome == "clear_error", (argv, err)
            assert "permission" in err.lower() or "not writable" in err, err
    finally:
        os.chmod(base, 0o755)
        os.chmod(ro_rec, 0o755)
    assert not list(base.iterdir())
