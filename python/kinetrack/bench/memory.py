"""Memory of chunked processing as a recording grows: synthetic thesis-device recordings of
several lengths go through the real commands (`kinetrack decode`, `kinetrack process`), each in
its own process, and that process's peak RSS is read from the kernel (wait4). Flat peaks mean the
work really streams in chunks.

The synthetic recordings are a simulated 60 s walk on the thesis device, repeated with the tick
counter running on, written through the recorder's own writer (raw bytes first)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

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
    writer = RecordingWriter(
        path, load_profile("thesis-nelson2005"), port="synthetic", placement="lower_back", subject="bench"
    )
    written = 0
    tile = 0
    while written < n_frames:
        n = min(per_tile, n_frames - written)
        ticks = ((ticks_unwrapped[:n] + tile * span) & 0xFFFF).astype(np.int64)
        buf = _core.encode_thesis(ticks, stream.data[:n])
        for i in range(0, len(buf), WRITE_CHUNK_BYTES):
            writer.write(buf[i : i + WRITE_CHUNK_BYTES])
        writer.tick()
        written += n
        tile += 1
    writer.finalise()
    return written


PEAK_TAG = "kinetrack-peak-rss-kb="


def _peak_rss_kb() -> int:
    """This process's own high-water RSS (VmHWM starts afresh at exec, unlike ru_maxrss, which
    would still hold the RSS of the large benchmark process it was forked from)."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    raise RuntimeError("no VmHWM in /proc/self/status")


def _run_measured(argv: list[str]) -> tuple[float, float]:
    """Run a step in its own process; return (wall seconds, that process's peak RSS in MB)."""
    t0 = time.perf_counter()
    proc = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed ({proc.returncode}): {proc.stderr.strip()[-500:]}")
    tags = [ln for ln in proc.stderr.splitlines() if ln.startswith(PEAK_TAG)]
    if not tags:
        raise RuntimeError(f"{' '.join(argv)} did not report its peak memory")
    return wall, int(tags[-1][len(PEAK_TAG) :]) / 1024.0


def measure(
    hours_list: list[float], work_dir: Path | None = None, progress: Callable[[str], object] = lambda _m: None
) -> list[dict]:
    own_tmp = work_dir is None
    root = Path(tempfile.mkdtemp(prefix="kinetrack-mem-")) if own_tmp else Path(work_dir)
    root.mkdir(parents=True, exist_ok=True)
    step = [sys.executable, "-m", "kinetrack.bench.memory"]
    records: list[dict] = []
    try:
        for hours in hours_list:
            trial = f"{hours:g}h"
            rec = root / f"rec-{trial}"
            if rec.exists():
                shutil.rmtree(rec)
            steps = {
                "record": step + ["make-recording", str(rec), str(hours)],
                "decode": step + ["cli", "decode", str(rec)],
                "process": step + ["cli", "process", str(rec)],
            }
            for method, argv in steps.items():
                progress(f"  {trial}: {method} ...")
                wall, rss_mb = _run_measured(argv)
                for metric, value, unit in (("wall_s", wall, "s"), ("peak_rss_mb", rss_mb, "MB")):
                    records.append(
                        {
                            "dataset": "synthetic-thesis-walk",
                            "trial": trial,
                            "method": method,
                            "metric": metric,
                            "value": value,
                            "unit": unit,
                        }
                    )
            raw_mb = (rec / "raw.bin").stat().st_size / 1e6
            records.append(
                {
                    "dataset": "synthetic-thesis-walk",
                    "trial": trial,
                    "method": "record",
                    "metric": "raw_mb",
                    "value": raw_mb,
                    "unit": "MB",
                }
            )
            shutil.rmtree(rec)
    finally:
        if own_tmp:
            shutil.rmtree(root, ignore_errors=True)
    return records


if __name__ == "__main__":
    # Steps of `measure`, each in its own process: `make-recording DIR HOURS` or `cli ARGS...`
    # (a kinetrack command run in this process); both end by reporting this process's peak RSS.
    if sys.argv[1] == "make-recording":
        frames = make_recording(Path(sys.argv[2]), float(sys.argv[3]))
        print(f"wrote {frames} frames to {sys.argv[2]}")
        code = 0
    else:
        from ..cli import main

        code = main(sys.argv[2:])
    print(f"{PEAK_TAG}{_peak_rss_kb()}", file=sys.stderr)
    sys.exit(code)
