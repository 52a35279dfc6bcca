"""Atomic outputs, locks and input protection (io/atomic.py, io/lock.py, io/outputs.py) under
exceptions, kill -9 and concurrent runs; real files and real processes, no mocks."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from kinetrack.io.atomic import (
    JOURNAL,
    OUTPUTS_MANIFEST,
    Commit,
    read_outputs_manifest,
    recover,
    sweep_temporaries,
    temporary_name,
    verify_outputs,
    write_json_atomic,
)
from kinetrack.io.lock import LockedError, folder_lock
from kinetrack.io.outputs import OutputError, output_dir, output_file


def commit_set(folder, tag: str, sizes=(1000, 200000, 50)) -> None:
    with Commit(folder) as c:
        for i, n in enumerate(sizes):
            c.write_bytes(f"f{i}.bin", (tag.encode() * n)[:n])


def state_of(folder) -> set[str]:
    """Which commit each listed file comes from (verified against the manifest)."""
    names = [f"f{i}.bin" for i in range(3)]
    verify_outputs(folder, names)
    return {(folder / n).read_bytes()[:1].decode() for n in names}


def test_commit_is_all_or_nothing_on_an_exception(tmp_path):
    commit_set(tmp_path, "a")
    with pytest.raises(RuntimeError):
        with Commit(tmp_path) as c:
            c.write_bytes("f0.bin", b"b" * 10)
            raise RuntimeError("disk full halfway")
    assert state_of(tmp_path) == {"a"}
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_an_interrupted_commit_rolls_forward(tmp_path):
    commit_set(tmp_path, "a")
    # A commit killed after its journal: two of three renames done.
    staged = {f"f{i}.bin": temporary_name(tmp_path / f"f{i}.bin") for i in range(3)}
    manifest = json.loads((tmp_path / OUTPUTS_MANIFEST).read_text())
    from kinetrack.io.atomic import sha256_of

    for name, tmp in staged.items():
        tmp.write_bytes(b"b" * 77)
        manifest["files"][name] = {"bytes": 77, "sha256": sha256_of(tmp)}
    write_json_atomic(tmp_path / JOURNAL, {"renames": [[t.name, n] for n, t in staged.items()], "manifest": manifest})
    for name in ("f0.bin", "f1.bin"):
        os.replace(staged[name], tmp_path / name)
    assert (tmp_path / JOURNAL).exists()
    assert state_of(tmp_path) == {"b"}  # a reader that can write the folder finishes the commit
    assert not (tmp_path / JOURNAL).exists() and not recover(tmp_path)


def test_a_changed_output_is_refused(tmp_path):
    commit_set(tmp_path, "a")
    p = tmp_path / "f1.bin"
    b = bytearray(p.read_bytes())
    b[1000] ^= 1
    p.write_bytes(bytes(b))
    with pytest.raises(Exception, match="differs from what was written"):
        verify_outputs(tmp_path, ["f1.bin"])


KILLED_COMMIT = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    from kinetrack.io.atomic import Commit
    folder, tag = Path(sys.argv[1]), sys.argv[2]
    while True:
        for t in (tag, tag.upper()):
            with Commit(folder) as c:
                for i, n in enumerate((1000, 2_000_000, 50)):
                    c.write_bytes(f"f{i}.bin", (t.encode() * n)[:n])
            print("committed", flush=True)
    """
)


@pytest.mark.slow
def test_kill_9_at_random_points_leaves_one_consistent_set(tmp_path):
    import random

    rnd = random.Random(17)
    commit_set(tmp_path, "a")
    for _ in range(12):
        proc = subprocess.Popen(
            [sys.executable, "-c", KILLED_COMMIT, str(tmp_path), "b"], stdout=subprocess.PIPE, text=True
        )
        proc.stdout.readline()  # at least one commit done, then kill at a random moment
        time.sleep(rnd.uniform(0.0, 0.05))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        recover(tmp_path)
        assert len(state_of(tmp_path)) == 1  # never a mix
    sweep_temporaries(tmp_path)
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_sweep_removes_only_dead_runs_temporaries(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".x.kt-{int(dead.stdout)}-abcd.tmp"
    mine = temporary_name(tmp_path / "x")
    stale.write_bytes(b"1")
    mine.write_bytes(b"2")
    assert sweep_temporaries(tmp_path) == [stale]
    assert mine.exists()


HOLD_LOCK = textwrap.dedent(
    """
    import sys, time
    from kinetrack.io.lock import folder_lock
    with folder_lock(sys.argv[1]):
        print("locked", flush=True)
        time.sleep(60)
    """
)


def test_a_second_writer_is_refused_and_a_killed_holder_frees_the_lock(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(LockedError, match=rf"being written by another kinetrack run \(pid {holder.pid}"):
            with folder_lock(tmp_path, wait_s=0.3):
                pass
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    with folder_lock(tmp_path, wait_s=2.0):  # the kernel dropped the dead holder's lock
        pass


def test_outputs_never_replace_a_recordings_files(tmp_path):
    rec = tmp_path / "rec"
    rec.mkdir()
    for name in ("raw.bin", "meta.json", "events.jsonl", "samples.parquet"):
        (rec / name).write_bytes(b"x")
        with pytest.raises(OutputError, match="is the input file"):
            output_file(rec / name, inputs=[rec])
    assert output_file(rec / "samples.parquet", inputs=[rec], allow=("samples.parquet",))
    with pytest.raises(OutputError, match="inside the input"):
        output_file(rec / "raw.bin" / "x", inputs=[rec])
    with pytest.raises(OutputError, match="existing directory"):
        output_file(rec, inputs=[])
    with pytest.raises(OutputError, match="existing file"):
        output_dir(rec / "raw.bin", inputs=[])
    # symlinked paths resolve to the same file
    (tmp_path / "link").symlink_to(rec)
    with pytest.raises(OutputError, match="is the input file"):
        output_file(tmp_path / "link" / "raw.bin", inputs=[rec])


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores folder permissions")
def test_an_unwritable_folder_is_named(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    with pytest.raises(OutputError, match="not writable"):
        output_file(ro / "x.json")


def test_a_units_next_commit_never_mixes_with_its_previous_set(tmp_path):
    with Commit(tmp_path, unit="report") as c:
        for name in ("report.html", "day-1.csv", "day-2.csv"):
            c.write_bytes(name, b"old " + name.encode())
    with Commit(tmp_path, unit="other") as c:
        c.write_bytes("tracks.parquet", b"t")
    with Commit(tmp_path, unit="report") as c:  # a shorter report: one day
        for name in ("report.html", "day-1.csv"):
            c.write_bytes(name, b"new " + name.encode())
    files = read_outputs_manifest(tmp_path)["files"]
    assert sorted(files) == ["day-1.csv", "report.html", "tracks.parquet"]
    assert not (tmp_path / "day-2.csv").exists()
    verify_outputs(tmp_path, list(files))


def test_a_journal_naming_paths_outside_the_folder_is_ignored(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    write_json_atomic(
        folder / JOURNAL, {"renames": [["x", "../victim.txt"]], "remove": ["../victim.txt"], "manifest": {}}
    )
    (folder / "x").write_text("evil")
    assert not recover(folder)
    assert victim.read_text() == "keep" and not (folder / JOURNAL).exists()


def test_readers_of_tracks_and_qc_trust_only_the_committed_pair(tmp_path):
    from kinetrack.estimate.qc import read_qc

    with Commit(tmp_path, unit="process") as c:
        c.write_json("qc.json", {"a": 1})
    assert read_qc(tmp_path) == {"a": 1}
    (tmp_path / "qc.json").write_text('{"a": 2}')  # written behind the commit's back
    with pytest.raises(Exception, match="differs from what was written"):
        read_qc(tmp_path)
