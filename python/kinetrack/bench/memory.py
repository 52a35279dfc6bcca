"""Memory of chunked processing as a recording grows: synthetic thesis-device recordings of
several lengths go through the real commands (`kinetrack decode`, `kinetrack process`), each in
its own process, and that process's peak RSS is read from the kernel (wait4). Flat peaks mean the
work really streams in chunks.

The synthetic recordings are a simulated 60 s walk on the thesis device, repeated with the tick
counter running on, written through the recorder's own writer (raw bytes first)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

WRITE_CHUNK_BYTES = 1 << 20


def make_recording(path: Path, hours: float, seed: int = 0) -> int:
    """Write a recording of `hours` of thesis-device data; returns the number of frames."""
    import numpy as np

    from .. import _core
    from ..calibrate import load_profile
    from ..io.recording_writer import RecordingWriter
    from ..sim import simulate

    stream = simulate("walking", device="thesis-nelson2005", seed=seed)
    ticks_unwrapped = np.round(stream.time_s * 512.0).astype(np.int64)
    span = int(ticks_unwrapped[-1] - ticks_unwrapped[0]) + int(np.median(np.diff(ticks_unwrapped)))
    per_tile = len(ticks_unwrapped)
    n_frames = int(hours * 3600.0 * per_tile / (span / 512.0))
    writer = RecordingWriter(path, load_profile("thesis-nelson2005"), port="synthetic",
                             placement="lower_back", subject="bench")
    written = 0
    tile = 0
    while written < n_frames:
        n = min(per_tile, n_frames - written)
        ticks = ((ticks_unwrapped[:n] + tile * span) & 0xFFFF).astype(np.int64)
        buf = _core.encode_thesis(ticks, stream.data[:n])
        for i in range(0, len(buf), WRITE_CHUNK_BYTES):
            writer.write(buf[i:i + WRITE_CHUNK_BYTES])
        writer.tick()
        written += n
        tile += 1
    writer.finalise()
    return written


def _run_measured(argv: list[str]) -> tuple[float, float, int]:
    """Run a command; return (wall seconds, peak RSS in MB, exit code) of that process alone."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
        raise RuntimeError(f"{' '.join(argv)} failed ({proc.returncode}): {err.strip()[-500:]}")
    return wall, usage.ru_maxrss / 1024.0, proc.returncode


def measure(hours_list: list[float], work_dir: Path | None = None,
            progress: Callable[[str], object] = lambda _m: None) -> list[dict]:
    own_tmp = work_dir is None
    root = Path(tempfile.mkdtemp(prefix="kinetrack-mem-")) if own_tmp else Path(work_dir)
    root.mkdir(parents=True, exist_ok=True)
    kinetrack = [sys.executable, "-m", "kinetrack"]
    records: list[dict] = []
    try:
        for hours in hours_list:
            trial = f"{hours:g}h"
            rec = root / f"rec-{trial}"
            if rec.exists():
                shutil.rmtree(rec)
            steps = {
                "record": [sys.executable, "-m", "kinetrack.bench.memory", str(rec), str(hours)],
                "decode": kinetrack + ["decode", str(rec)],
                "process": kinetrack + ["process", str(rec)],
            }
            for method, argv in steps.items():
                progress(f"  {trial}: {method} ...")
                wall, rss_mb, _ = _run_measured(argv)
                for metric, value, unit in (("wall_s", wall, "s"), ("peak_rss_mb", rss_mb, "MB")):
                    records.append({"dataset": "synthetic-thesis-walk", "trial": trial,
                                    "method": method, "metric": metric, "value": value,
                                    "unit": unit})
            raw_mb = (rec / "raw.bin").stat().st_size / 1e6
            records.append({"dataset": "synthetic-thesis-walk", "trial": trial, "method": "record",
                            "metric": "raw_mb", "value": raw_mb, "unit": "MB"})
            shutil.rmtree(rec)
    finally:
        if own_tmp:
            shutil.rmtree(root, ignore_errors=True)
    return records


if __name__ == "__main__":
    frames = make_recording(Path(sys.argv[1]), float(sys.argv[2]))
    print(f"wrote {frames} frames to {sys.argv[1]}")
