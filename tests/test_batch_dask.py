"""`kinetrack batch --scheduler`: the same study through a real Dask cluster (a `dask
scheduler` and two `dask worker` processes started here on 127.0.0.1) gives the same study
tables as the local run, computed in the worker processes (not in the caller)."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from kinetrack.batch import parse_settings, run_batch

distributed = pytest.importorskip(
    "distributed", reason="Dask distributed is not installed (pip install 'dask[distributed]')"
)
DATA = Path(os.environ.get("KINETRACK_DATA", "/work/shared/data")) / "device-files"
if not DATA.is_dir():
    pytest.skip(f"device files not found at {DATA}", allow_module_level=True)
DASK = Path(sys.executable).with_name("dask")
if not DASK.exists():
    pytest.skip(f"the dask command line ({DASK}) is missing", allow_module_level=True)

pytestmark = pytest.mark.slow


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster(tmp_path):
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    common = dict(cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = [
        subprocess.Popen(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], **common
        )
    ]
    try:
        for i in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        str(DASK),
                        "worker",
                        addr,
                        "--host",
                        "127.0.0.1",
                        "--nthreads",
                        "1",
                        "--no-dashboard",
                        "--name",
                        f"w{i}",
                        "--local-directory",
                        str(tmp_path / f"w{i}"),
                    ],
                    **common,
                )
            )
        deadline = time.monotonic() + 60
        while True:
            try:
                with distributed.Client(addr, timeout="5s") as c:
                    c.wait_for_workers(2, timeout=max(1, deadline - time.monotonic()))
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline:
                    pytest.fail("the Dask cluster did not come up within 60 s")
                time.sleep(0.5)
        yield addr
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_dask_cluster_gives_the_local_outputs(tmp_path, cluster):
    data = tmp_path / "data"
    data.mkdir()
    for f in ("gnactv_sample.bin", "actigraph.gt3x", "mtx_12.5Hz_acc_gyro.BIN", "ax6_sample.cwa"):
        shutil.copy(DATA / f, data / f)
    (data / "bad.cwa").write_bytes((DATA / "ax3_sample.cwa").read_bytes()[:1024])
    settings = parse_settings({"session": {"with_falls": False, "tz": "Europe/Berlin"}, "output": {"html": False}})
    local = run_batch(data, tmp_path / "local", settings, workers=1, quiet=True)
    remote = run_batch(data, tmp_path / "dask", settings, scheduler=cluster, quiet=True)
    assert [(r["id"], r["status"]) for r in remote["rows"]] == [(r["id"], r["status"]) for r in local["rows"]]
    assert {r["id"]: r["status"] for r in remote["rows"]}["bad.cwa"] == "error"
    for name in ("person_days.parquet", "persons.parquet"):
        pd.testing.assert_frame_equal(
            pd.read_parquet(tmp_path / "local" / "study" / name), pd.read_parquet(tmp_path / "dask" / "study" / name)
        )
    pids = {
        json.loads(p.read_text())["worker_pid"] for p in (tmp_path / "dask" / "recordings").glob("*/recording.json")
    }
    assert os.getpid() not in pids and 1 <= len(pids) <= 2
