"""Run a batch: find the recordings, skip those already done with the same settings and the
same content, analyse the rest in parallel (local processes by default, or a Dask distributed
cluster), show progress (a bar with ETA on a terminal, log lines otherwise), and write the
study outputs and a summary. A recording that fails is listed with its error; the others go on."""

from __future__ import annotations

import json
import logging
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from .. import progress
from ..errors import KinetrackError
from .discover import Item, content_hash, find_recordings
from .settings import BatchSettings
from .study import write_study
from .worker import DONE_FILE, process_one

log = logging.getLogger(__name__)


def _already_done(out: Path, item: Item, digest: str, chash: str) -> dict | None:
    f = out / "recordings" / item.id / DONE_FILE
    try:
        rec = json.loads(f.read_text())
    except (OSError, ValueError):
        return None
    if rec.get("settings_digest") == digest and rec.get("content_hash") == chash and rec["row"].get("status") == "ok":
        return {**rec["row"], "status": "skipped (done)", "seconds": 0.0}
    return None


class Progress(progress.Progress):
    """One recording per step: the bar shows which finished; without a terminal, a log line
    for every recording (with the ETA)."""

    def __init__(self, total: int, quiet: bool = False) -> None:
        super().__init__(total, "batch", "rec", quiet=quiet)

    def update(self, row: dict) -> None:  # type: ignore[override]
        note = f"{row['id']}: {row['status']} ({row.get('seconds') or 0:.1f} s)"
        super().update(1, note=note, force_log=True)


def _local(jobs: list[tuple], workers: int, progress: Progress, rows: list[dict]) -> None:
    if workers <= 1:
        for args in jobs:
            row = process_one(*args)
            rows.append(row)
            progress.update(row)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        pending = {pool.submit(process_one, *args): args for args in jobs}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                args = pending.pop(fut)
                try:
                    row = fut.result()
                except Exception as exc:  # noqa: BLE001 - a crashed worker process fails its recording only
                    item = args[0]
                    row = {
                        **item,
                        "person": item["id"],
                        "status": "error",
                        "error": f"worker failed: {exc}",
                        "days": 0,
                        "seconds": None,
                    }
                rows.append(row)
                progress.update(row)


def _dask(jobs: list[tuple], address: str, progress: Progress, rows: list[dict]) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise KinetrackError("--scheduler needs Dask distributed: pip install 'dask[distributed]'") from None
    try:
        client = Client(address, timeout="10s")
    except OSError as exc:
        raise KinetrackError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    try:
        futs = {
            client.submit(process_one, *args, pure=False, key=f"kinetrack-{args[0]['id']}-{time.time_ns()}"): args
            for args in jobs
        }
        for fut in as_completed(list(futs)):
            args = futs[fut]
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker fails its recording only
                item = args[0]
                row = {
                    **item,
                    "person": item["id"],
                    "status": "error",
                    "error": f"worker failed: {exc}",
                    "days": 0,
                    "seconds": None,
                }
            rows.append(row)
            progress.update(row)
    finally:
        client.close()


def run_batch(
    data_dir: str | Path,
    out_dir: str | Path,
    settings: BatchSettings,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    quiet: bool = False,
) -> dict[str, Any]:
    """Analyse every recording under `data_dir` into `out_dir`; returns {"rows", "passed",
    "files"} (rows: one per recording with status "ok", "skipped (done)" or "error")."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "settings.json").write_text(json.dumps({"digest": settings.digest, **settings.to_dict()}, indent=1))
    items, passed = find_recordings(data_dir, with_tables=settings.columns is not None)
    if not items:
        raise KinetrackError(f"no recordings found under {data_dir}")
    sdict = settings.to_dict()
    sdict.setdefault("columns", None)
    jobs, rows = [], []
    for item in items:
        chash = content_hash(item.path)
        done = _already_done(out, item, settings.digest, chash)
        if done is not None:
            rows.append(done)
            continue
        jobs.append((item.__dict__.copy(), sdict, str(out), chash, settings.digest))
    log.info("%d recordings: %d to analyse, %d already done", len(items), len(jobs), len(rows))
    progress = Progress(len(jobs), quiet)
    t0 = time.perf_counter()
    try:
        if scheduler:
            _dask(jobs, scheduler, progress, rows)
        else:
            _local(jobs, workers or os.cpu_count() or 1, progress, rows)
    finally:
        progress.close()
    wall_s = time.perf_counter() - t0
    rows.sort(key=lambda r: r["id"])
    files = write_study(out, rows, passed, wall_s)
    return {"rows": rows, "passed": passed, "files": files, "wall_s": wall_s}


def summary_table(rows: list[dict]) -> str:
    """The final table: one line per recording."""
    head = ("recording", "status", "samples", "days", "seconds", "error")
    lines = [
        [
            r["id"],
            r["status"],
            "" if r.get("samples") is None else str(r["samples"]),
            str(r.get("days", "")),
            "" if r.get("seconds") is None else f"{r['seconds']:.1f}",
            r.get("error", "")[:80],
        ]
        for r in rows
    ]
    w = [max(len(h), *(len(x[i]) for x in lines)) for i, h in enumerate(head)]
    fmt = "  ".join(f"{{:{n}}}" for n in w)
    ok = sum(r["status"] == "ok" for r in rows)
    skipped = sum(r["status"].startswith("skipped") for r in rows)
    bad = sum(r["status"] == "error" for r in rows)
    return "\n".join(
        [
            fmt.format(*head),
            fmt.format(*("-" * n for n in w)),
            *(fmt.format(*x) for x in lines),
            f"{ok} analysed, {skipped} already done, {bad} failed",
        ]
    )
