"""`kinetrack bench read`: device-file read throughput side by side — kinetrack's readers
(core decoders, SI chunks) against actfast, pygt3x and scikit-digital-health on the same files,
in MB/s of file and samples/s, with kinetrack's ratio to the fastest peer per file — and a
synthetic Axivity AX6 week at 100 Hz (the patient simulator's week, written as a real .cwa)
read + processed (Session) + reported, in a child process that measures its own wall time, CPU
time and peak RSS (VmHWM).

Fair to every reader: each (file, reader) pair runs in a fresh child process (so no reader
inherits a heap another one grew: with glibc, how much a read pays in page faults depends on
what the process allocated and freed before), with the file in the page cache, one untimed
warm-up read after its imports (recorded as `first_read_s`), then timed reads (at least
`--repeats`, and for at least `--min-time-s`); the figures are the best wall time and the best
CPU time of those.

Peers: `actfast.read(path)` (.cwa, GENEActiv .bin, .gt3x), `pygt3x.reader.FileReader(path)
.to_pandas()` (.gt3x), `skdh.io.ReadCwa / ReadBin().predict(file=path)`; a reader that cannot
read a file (actfast on GT9X Link and NEO layouts, skdh on the truncated GENEActiv file) is
recorded with its error, not timed."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

DEFAULT_FILES = (
    "ax3_sample.cwa",
    "ax6_testfile.cwa",
    "geneactiv.bin",
    "GENEActiv_testfile.bin",
    "actigraph.gt3x",
    "small.gt3x",
    "neo.gt3x",
    "mtx_100Hz_acc_HR_temp.BIN",
)
PEAK_TAG = "kinetrack-read-child="
TIME_TAG = "kinetrack-read-time="


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data-dir", default=None, help="device files (default: $KINETRACK_DATA/device-files)")
    p.add_argument("--files", nargs="*", default=list(DEFAULT_FILES))
    p.add_argument("--repeats", type=int, default=10, help="timed reads per reader and file (after one warm-up)")
    p.add_argument(
        "--min-time-s", type=float, default=1.0, help="and keep reading a file until this long has passed (per reader)"
    )
    p.add_argument("--synthetic-day", action="store_true", help="also time all readers on a synthetic 1-day AX6 .cwa")
    p.add_argument("--week-days", type=int, default=7, help="days of the synthetic AX6 recording (0: skip)")
    p.add_argument("--week-html", action="store_true", help="the week's report includes report.html")
    p.add_argument("--work-dir", default=None, help="keep the synthetic .cwa files here (reused when present)")
    p.add_argument(
        "--batch-copies", type=int, default=0, help="also time `batch` of this many copies on 1 and 2 workers"
    )
    p.add_argument("--batch-file", default="small.gt3x", help="the device file copied for --batch-copies")
    p.add_argument("--out", default=None, help="JSON file for the records")


# --- readers ------------------------------------------------------------------------------


def _kinetrack(path: Path) -> int:
    from ..io.devices import open_device_file

    return sum(len(c.time_s) for c in open_device_file(path).iter_chunks(200_000))


def _actfast(path: Path) -> int:
    import actfast

    d = actfast.read(str(path))
    n = max((len(v["acceleration"]) for v in d["timeseries"].values() if "acceleration" in v), default=0)
    if n == 0:
        raise RuntimeError("no acceleration samples returned")
    return n


def _pygt3x(path: Path) -> int:
    from pygt3x.reader import FileReader

    with FileReader(str(path)) as r:
        return len(r.to_pandas())


def _skdh(path: Path) -> int:
    import skdh

    reader = skdh.io.ReadCwa() if path.suffix.lower() == ".cwa" else skdh.io.ReadBin()
    res = reader.predict(file=str(path))
    return len(res["time"])


READERS = {"kinetrack": _kinetrack, "actfast": _actfast, "pygt3x": _pygt3x, "skdh": _skdh}
PEERS = {"cwa": ("actfast", "skdh"), "geneactiv": ("actfast", "skdh"), "gt3x": ("actfast", "pygt3x")}


def readers_for(fmt: str) -> dict:
    return {name: READERS[name] for name in ("kinetrack", *PEERS.get(fmt, ()))}


def time_reader(fn, path: Path, repeats: int, min_time_s: float = 0.0) -> dict:
    """One warm-up read, then timed ones — at least `repeats`, and more until `min_time_s`
    have passed (so a small file's best is not one unlucky moment on a loaded machine): the
    first read's wall time, and the best wall and CPU time (both in this process)."""
    t0 = time.perf_counter()
    n = fn(path)
    first = time.perf_counter() - t0
    best, best_cpu, done = float("inf"), float("inf"), 0
    start = time.perf_counter()
    while done < repeats or time.perf_counter() - start < min_time_s:
        t0, c0 = time.perf_counter(), time.process_time()
        n = fn(path)
        best_cpu = min(best_cpu, time.process_time() - c0)
        best = min(best, time.perf_counter() - t0)
        done += 1
    return {"first_read_s": first, "read_s": best, "cpu_s": best_cpu, "samples": n, "reads": done}


#: What each reader imports, loaded before its first (warm-up) read is timed.
READER_MODULES = {"kinetrack": "kinetrack.io.devices", "actfast": "actfast", "pygt3x": "pygt3x.reader", "skdh": "skdh"}


def time_child(reader: str, path: str, repeats: int, min_time_s: float) -> None:
    """`time_reader` of one reader on one file, in this (fresh) process; prints the figures
    or the reader's error."""
    import importlib
    import logging

    logging.disable(logging.WARNING)  # kinetrack's "zone assumed" warning, once per read
    try:
        importlib.import_module(READER_MODULES[reader])
        got = time_reader(READERS[reader], Path(path), repeats, min_time_s)
    except Exception as exc:  # noqa: BLE001 - a peer that cannot read a file is recorded
        got = {"error": " ".join(str(exc).split())[:200]}
    print(TIME_TAG + json.dumps(got), flush=True)


def time_in_child(reader: str, path: Path, repeats: int, min_time_s: float) -> dict:
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "kinetrack.bench.read",
            "time-child",
            reader,
            str(path),
            str(repeats),
            str(min_time_s),
        ],
        capture_output=True,
        text=True,
    )
    tag = [ln for ln in proc.stdout.splitlines() if ln.startswith(TIME_TAG)]
    if not tag:
        return {"error": f"the timing child failed: {' '.join(proc.stderr.split()[-30:])}"[:300]}
    return json.loads(tag[-1][len(TIME_TAG) :])


# --- synthetic AX6 .cwa --------------------------------------------------------------------

ACC_COUNTS_PER_G = 2048.0  # ±16 g in int16 (light-field accel scale code 3)
GYR_DPS = 2000.0  # gyro range (code 2)
SAMPLES_PER_BLOCK = 40
RATE_CODE_100HZ_16G = 0x0A


def _packed_timestamps(unix_s: np.ndarray) -> np.ndarray:
    import pandas as pd

    d = pd.DatetimeIndex(pd.to_datetime(unix_s, unit="s"))
    return (
        ((d.year.to_numpy() - 2000) << 26)
        | (d.month.to_numpy() << 22)
        | (d.day.to_numpy() << 17)
        | (d.hour.to_numpy() << 12)
        | (d.minute.to_numpy() << 6)
        | d.second.to_numpy()
    ).astype(np.uint32)


def cwa_header(device_id: int = 4242) -> bytes:
    h = bytearray(b"\xff" * 1024)
    h[0:2] = b"MD"
    h[2:4] = (1020).to_bytes(2, "little")
    h[4] = 0x64  # AX6
    h[5:7] = (device_id & 0xFFFF).to_bytes(2, "little")
    h[7:11] = (1).to_bytes(4, "little")
    h[11:13] = (device_id >> 16).to_bytes(2, "little")
    h[35] = 2  # gyro 2000 dps
    h[36] = RATE_CODE_100HZ_16G
    h[41] = 54
    h[64:512] = b" " * 448
    return bytes(h)


def cwa_blocks(t0_unix_s: float, first_sequence: int, acc_m_s2: np.ndarray, gyr_rad_s: np.ndarray) -> bytes:
    """AX6 data blocks (40 samples each, 100 Hz) of samples starting at `t0_unix_s`."""
    from ..constants import GRAVITY_M_S2

    n_blocks = len(acc_m_s2) // SAMPLES_PER_BLOCK
    n = n_blocks * SAMPLES_PER_BLOCK
    acc = np.clip(np.round(acc_m_s2[:n] / GRAVITY_M_S2 * ACC_COUNTS_PER_G), -32768, 32767).astype("<i2")
    gyr = np.clip(np.round(np.degrees(gyr_rad_s[:n]) * 32768.0 / GYR_DPS), -32768, 32767).astype("<i2")
    data = np.concatenate([gyr, acc], axis=1).reshape(n_blocks, SAMPLES_PER_BLOCK * 6)
    blocks = np.zeros((n_blocks, 512), dtype=np.uint8)
    start = t0_unix_s + np.arange(n_blocks) * (SAMPLES_PER_BLOCK / 100.0)
    whole = np.floor(start)
    frac15 = np.round((start - whole) * 32768.0).astype(np.int64)
    carry = frac15 >= 32768
    whole[carry] += 1
    frac15[carry] = 0
    f16 = frac15 << 1
    ts_offset = -((f16 * 100) >> 16)  # sample 0 at whole + fraction
    blocks[:, 0:2] = np.frombuffer(b"AX", np.uint8)
    blocks[:, 2:4] = np.frombuffer((508).to_bytes(2, "little"), np.uint8)
    blocks[:, 4:6] = (0x8000 | frac15).astype("<u2").view(np.uint8).reshape(-1, 2)
    blocks[:, 10:14] = (first_sequence + np.arange(n_blocks)).astype("<u4").view(np.uint8).reshape(-1, 4)
    blocks[:, 14:18] = _packed_timestamps(whole).astype("<u4").view(np.uint8).reshape(-1, 4)
    light = (3 << 13) | (2 << 10) | 300
    blocks[:, 18:20] = np.frombuffer(light.to_bytes(2, "little"), np.uint8)
    blocks[:, 20:22] = np.frombuffer((256).to_bytes(2, "little"), np.uint8)
    blocks[:, 23] = 200
    blocks[:, 24] = RATE_CODE_100HZ_16G
    blocks[:, 25] = 0x62
    blocks[:, 26:28] = ts_offset.astype("<i2").view(np.uint8).reshape(-1, 2)
    blocks[:, 28:30] = np.frombuffer((SAMPLES_PER_BLOCK).to_bytes(2, "little"), np.uint8)
    blocks[:, 30:510] = data.view(np.uint8).reshape(n_blocks, 480)
    words = blocks.view("<u2")
    words[:, 255] = (-(words[:, :255].sum(axis=1, dtype=np.int64))) & 0xFFFF
    return blocks.tobytes()


def write_synthetic_ax6(path: Path, days: int, seed: int = 0, start: str = "2026-03-23T00:00:00") -> int:
    """The patient simulator's `days` at 100 Hz (lower back) as an AX6 .cwa; returns samples."""
    import pandas as pd

    from ..sim.patient import plan_days, render_day

    t0 = pd.Timestamp(start).value / 1e9
    plans = plan_days(days, seed=seed, fall_day=min(3, days - 1))
    written, seq = 0, 0
    carry_a = np.zeros((0, 3))
    carry_g = np.zeros((0, 3))
    tmp = path.with_suffix(".part")
    with open(tmp, "wb") as fh:
        fh.write(cwa_header())
        for k, plan in enumerate(plans):
            for h0 in np.arange(0.0, 86400.0, 3600.0):
                d = render_day(plan, rate_hz=100.0, seed=seed, window_s=(h0, h0 + 3600.0))
                a = np.concatenate([carry_a, d.acc_m_s2])
                g = np.concatenate([carry_g, d.gyr_rad_s])
                nb = len(a) // SAMPLES_PER_BLOCK
                fh.write(cwa_blocks(t0 + written / 100.0, seq, a, g))
                used = nb * SAMPLES_PER_BLOCK
                carry_a, carry_g = a[used:], g[used:]
                written += used
                seq += nb
    os.replace(tmp, path)
    return written


# --- the week: read + process + report in a child ----------------------------------------


def week_child(path: str, out_dir: str, html: bool) -> None:
    """Read → Session → report (tables, data dictionary; report.html with `html`) of one device
    file, in this (fresh) process; prints figures."""
    from ..batch.settings import parse_settings
    from ..batch.worker import process_one

    w0, c0 = time.perf_counter(), time.process_time()
    settings = parse_settings({"session": {"tz": "Europe/Berlin"}, "output": {"html": html}}).to_dict()
    settings["columns"] = None
    row = process_one({"id": Path(path).name, "path": path, "kind": "cwa"}, settings, out_dir, "-", "-")
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    with open("/proc/self/status") as fh:
        hwm_kb = next(int(ln.split()[1]) for ln in fh if ln.startswith("VmHWM:"))
    print(PEAK_TAG + json.dumps({"row": row, "wall_s": wall, "cpu_s": cpu, "peak_rss_mb": hwm_kb / 1024.0}))


def run(args: argparse.Namespace) -> int:

    data = Path(args.data_dir or Path(os.environ.get("KINETRACK_DATA", "/work/shared/data")) / "device-files")
    own_tmp = not args.work_dir
    work = Path(args.work_dir) if args.work_dir else Path(tempfile.mkdtemp(prefix="kinetrack-bench-read-"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        return _run(args, data, work)
    finally:
        if own_tmp:
            import shutil

            shutil.rmtree(work, ignore_errors=True)


def _run(args: argparse.Namespace, data: Path, work: Path) -> int:
    from ..io.devices import detect_format

    records: list[dict] = []

    def rec(trial, method, metric, value, unit, **extra):
        r = {
            "dataset": "device-files",
            "trial": trial,
            "method": method,
            "metric": metric,
            "value": value,
            "unit": unit,
            **extra,
        }
        records.append(r)
        print(json.dumps(r), flush=True)

    paths = [data / f for f in args.files]
    if args.synthetic_day:
        day = work / "synthetic_ax6_1day.cwa"
        if not day.exists():
            print(f"writing {day} ...", file=sys.stderr)
            write_synthetic_ax6(day, 1)
        paths.append(day)
    for path in paths:
        fmt = detect_format(path)
        mb = path.stat().st_size / 1e6
        mbs: dict[str, tuple[float, float]] = {}
        for name in readers_for(fmt):
            got = time_in_child(name, path, args.repeats, args.min_time_s)
            if "error" in got:
                rec(path.name, name, "error", got["error"], "")
                continue
            n = got["samples"]
            rec(path.name, name, "read_s", got["read_s"], "s", samples=n, reads=got["reads"])
            rec(path.name, name, "cpu_s", got["cpu_s"], "s")
            rec(path.name, name, "first_read_s", got["first_read_s"], "s")
            rec(path.name, name, "mb_per_s", mb / got["read_s"], "MB/s")
            rec(path.name, name, "samples_per_s", n / got["read_s"], "1/s")
            rec(path.name, name, "mb_per_cpu_s", mb / got["cpu_s"], "MB/s")
            mbs[name] = (mb / got["read_s"], mb / got["cpu_s"])
        peers = {k: v for k, v in mbs.items() if k != "kinetrack"}
        if "kinetrack" in mbs and peers:
            for i, metric in enumerate(("ratio_vs_fastest_peer", "cpu_ratio_vs_fastest_peer")):
                fastest = max(peers, key=lambda k: peers[k][i])
                rec(path.name, "kinetrack", metric, mbs["kinetrack"][i] / peers[fastest][i], "x", peer=fastest)
        rec(path.name, "-", "loadavg_1min", os.getloadavg()[0], "1")
    if args.week_days > 0:
        week = work / f"synthetic_ax6_{args.week_days}d.cwa"
        if not week.exists():
            print(f"writing {week} (the simulator's {args.week_days} days at 100 Hz) ...", file=sys.stderr)
            t0 = time.perf_counter()
            n = write_synthetic_ax6(week, args.week_days)
            print(
                f"  {n} samples, {week.stat().st_size / 1e6:.0f} MB in {time.perf_counter() - t0:.0f} s",
                file=sys.stderr,
            )
        out_dir = work / "week-report"
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "kinetrack.bench.read",
                "week-child",
                str(week),
                str(out_dir),
                str(int(args.week_html)),
            ],
            capture_output=True,
            text=True,
        )
        tag = [ln for ln in proc.stdout.splitlines() if ln.startswith(PEAK_TAG)]
        if proc.returncode != 0 or not tag:
            print(proc.stderr[-2000:], file=sys.stderr)
            raise RuntimeError("the week child failed")
        got = json.loads(tag[-1][len(PEAK_TAG) :])
        trial = week.name
        for metric, unit in (("wall_s", "s"), ("cpu_s", "s"), ("peak_rss_mb", "MB")):
            rec(
                trial,
                "kinetrack read+session+report",
                metric,
                got[metric],
                unit,
                status=got["row"]["status"],
                samples=got["row"].get("samples"),
                days=got["row"].get("days"),
                error=got["row"].get("error"),
            )
        rec(trial, "kinetrack", "file_mb", week.stat().st_size / 1e6, "MB")
    if args.batch_copies > 0:
        _batch_scaling(data / args.batch_file, args.batch_copies, work, rec)
    if args.out:
        Path(args.out).write_text(json.dumps(records, indent=1))
    print(throughput_table(records), file=sys.stderr)
    return 0


def throughput_table(records: list[dict]) -> str:
    """The throughput records as a Markdown table: per file and reader, MB/s of file and
    millions of samples/s (best wall time), and kinetrack's ratio to the fastest peer."""
    by: dict[str, dict[str, dict[str, Any]]] = {}
    for r in records:
        if r.get("dataset") == "device-files":
            by.setdefault(r["trial"], {}).setdefault(r["method"], {})[r["metric"]] = r
    readers = [m for m in READERS if any(m in v for v in by.values())]
    lines = ["| file | " + " | ".join(readers) + " | kinetrack / fastest peer |", "|---" * (len(readers) + 2) + "|"]
    for trial, methods in by.items():
        if not any("mb_per_s" in methods.get(m, {}) for m in readers):
            continue
        cells = []
        for m in readers:
            got = methods.get(m, {})
            if "mb_per_s" in got:
                cells.append(f"{got['mb_per_s']['value']:.0f} MB/s, {got['samples_per_s']['value'] / 1e6:.1f} M/s")
            else:
                cells.append("error" if "error" in got else "")
        ratio = methods.get("kinetrack", {}).get("ratio_vs_fastest_peer")
        cells.append(f"{ratio['value']:.2f}x ({ratio['peer']})" if ratio else "no peer reads it")
        lines.append(f"| {trial} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _batch_scaling(src: Path, copies: int, work: Path, rec) -> None:
    """`run_batch` of `copies` copies of one file on 1 and on 2 local workers (wall time and
    speed-up); the two runs' study tables must be equal."""
    import shutil

    import pandas as pd

    from ..batch import parse_settings, run_batch

    data = work / "batch-data"
    shutil.rmtree(data, ignore_errors=True)
    data.mkdir(parents=True)
    for i in range(copies):
        shutil.copy(src, data / f"p{i:03d}{src.suffix}")
    settings = parse_settings({"session": {"with_falls": False}, "output": {"html": False}})
    walls = {}
    for workers in (1, 2):
        out = work / f"batch-out-{workers}"
        shutil.rmtree(out, ignore_errors=True)
        t0, c0 = time.perf_counter(), time.process_time()
        res = run_batch(data, out, settings, workers=workers, quiet=True)
        walls[workers] = time.perf_counter() - t0
        # The batch's own serial part (finding and hashing the files, the study tables; with a
        # pool, also handing the jobs out), in this process.
        rec(f"batch {copies} x {src.name}", f"{workers} workers", "parent_cpu_s", time.process_time() - c0, "s")
        ok = sum(r["status"] == "ok" for r in res["rows"])
        rec(f"batch {copies} x {src.name}", f"{workers} workers", "wall_s", walls[workers], "s", ok=ok)
        # Load or serialisation? The workers' CPU seconds, their voluntary context switches
        # (blocked: I/O, a lock, a pipe) and involuntary ones (preempted: other processes).
        for key, unit in (("cpu_s", "s"), ("waits", "1"), ("preempted", "1")):
            total = sum(float(r.get(key) or 0) for r in res["rows"])
            rec(f"batch {copies} x {src.name}", f"{workers} workers", f"workers_{key}", total, unit)
        rec(f"batch {copies} x {src.name}", f"{workers} workers", "loadavg_1min", os.getloadavg()[0], "1")
    same = pd.read_parquet(work / "batch-out-1/study/person_days.parquet").equals(
        pd.read_parquet(work / "batch-out-2/study/person_days.parquet")
    )
    rec(f"batch {copies} x {src.name}", "2 vs 1 workers", "speedup", walls[1] / walls[2], "x", identical_outputs=same)


if __name__ == "__main__":
    if sys.argv[1] == "week-child":
        week_child(sys.argv[2], sys.argv[3], sys.argv[4] == "1")
    elif sys.argv[1] == "time-child":
        time_child(sys.argv[2], sys.argv[3], int(sys.argv[4]), float(sys.argv[5]))
