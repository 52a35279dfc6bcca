"""One recording through the pipeline, in a worker process (local pool or Dask worker): read
it in chunks, feed a Session, write its tables and report into its own folder, and leave a
`recording.json` (settings digest, content hash, metadata, issues, day and person rows) that
marks it done. Any failure is returned as this recording's error, never raised, so one bad file
does not stop a batch."""

from __future__ import annotations

import json
import os
import resource
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from ..heap import keep_large_blocks_on_heap

DONE_FILE = "recording.json"


def _clean(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, float) and not np.isfinite(v):
        return None
    return v


def _device_blocks(rec, chunk_samples: int):
    for c in rec.iter_chunks(chunk_samples):
        gyr = c.gyr_rad_s if c.gyr_rad_s is not None else np.zeros_like(c.acc_m_s2)
        yield c.time_s, c.acc_m_s2, gyr


def _run_device(item: dict, settings: dict, out: Path) -> dict[str, Any]:
    from ..analyse.report import run_session, session_clock, session_qc, write_report
    from ..constants import GRAVITY_M_S2
    from ..io.devices import open_device_file
    from ..session import Session, SessionSettings
    from ..timebase import Clock

    s = settings["session"]
    rec = open_device_file(item["path"], tz=s["tz"], columns=settings.get("columns"))
    m = rec.meta
    session = Session(
        s["profile"],
        SessionSettings(
            placement=s["placement"],
            with_falls=s["with_falls"],
            tz=m.tz,
            start_utc=m.start_utc,
            ranges_from_profile=False,
            acc_range_m_s2=None if m.range_g is None else m.range_g * GRAVITY_M_S2,
            position=False,  # a study reads no per-sample position: the thesis filter is not run
        ),
    )
    col = run_session(session, _device_blocks(rec, settings["read"]["chunk_samples"]))
    qc = {"source": item["path"], "issues": len(rec.issues), **session_qc(col.qc)}
    title = f"kinetrack report: {item['id']} ({m.device} {m.serial})".strip()
    report = write_report(
        out,
        col,
        session.analysis_params,
        title,
        qc,
        session.day_offset_s,
        settings["output"]["html"],
        clock=session_clock(session.settings),
        meta=m.to_dict(),
        placement=s["placement"],
    )
    clock = Clock(m.start_utc, m.tz)
    t_end = float(col.qc.get("last_time_s", 0.0) or 0.0)
    # Day k of the session is the k-th local day from the one holding device time 0.
    dates = [d.isoformat() for d, _, _ in clock.days(0.0, max(t_end, 1.0) + 86400.0)]
    return {"meta": m.to_dict(), "issues": rec.issues, "samples": col.samples, "report": report, "dates": dates}


def _run_kinetrack(item: dict, settings: dict, out: Path) -> dict[str, Any]:
    from ..analyse.report import report_recording

    report = report_recording(item["path"], out, with_falls=settings["session"]["with_falls"])
    return {
        "meta": {"format": "kinetrack", "path": item["path"]},
        "issues": [],
        "samples": None,
        "report": report,
        "dates": [],
    }


def _usage_since(ru0) -> dict[str, Any]:
    """This recording's CPU seconds and context switches: `waits` (voluntary: blocked on I/O, a
    lock, a pipe) and `preempted` (involuntary: the core was given to another process — load)."""
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return {
        "cpu_s": round(ru.ru_utime + ru.ru_stime - ru0.ru_utime - ru0.ru_stime, 3),
        "waits": ru.ru_nvcsw - ru0.ru_nvcsw,
        "preempted": ru.ru_nivcsw - ru0.ru_nivcsw,
    }


def process_one(item: dict, settings: dict, out_root: str, content_hash: str, settings_digest: str) -> dict[str, Any]:
    """Analyse one recording into `out_root/recordings/<id>/`; returns its summary row (status
    "ok" or "error" with the message)."""
    keep_large_blocks_on_heap()  # this may be a fresh pool or Dask worker process
    t0 = time.perf_counter()
    ru0 = resource.getrusage(resource.RUSAGE_SELF)
    out = Path(out_root) / "recordings" / item["id"]
    out.mkdir(parents=True, exist_ok=True)
    done = out / DONE_FILE
    if done.exists():
        done.unlink()  # an earlier result with other settings or content is stale now
    person = item["id"].rsplit(".", 1)[0] if item["kind"] != "kinetrack" else item["id"]
    row: dict[str, Any] = {"id": item["id"], "person": person, "kind": item["kind"], "path": item["path"]}
    try:
        run = _run_kinetrack if item["kind"] == "kinetrack" else _run_device
        got = run(item, settings, out)
        days = []
        for d in got["report"]["days"]:
            k = int(d.get("day", len(days)))
            date = got["dates"][k] if 0 <= k < len(got["dates"]) else None
            days.append({"person": person, "recording": item["id"], "date": date, **d})
        person_row = {"person": person, "recording": item["id"], **got["report"]["person"]}
        row.update(
            status="ok",
            error="",
            samples=got["samples"],
            days=len(days),
            issues=len(got["issues"]),
            seconds=round(time.perf_counter() - t0, 3),
            **_usage_since(ru0),
        )
        record = {
            "row": row,
            "content_hash": content_hash,
            "settings_digest": settings_digest,
            "meta": got["meta"],
            "issues": got["issues"],
            "day_rows": days,
            "person_row": person_row,
            "files": got["report"]["files"],
            "worker_pid": os.getpid(),
        }
        tmp = done.with_suffix(".tmp")
        tmp.write_text(json.dumps(_clean(record), indent=1, default=str))
        os.replace(tmp, done)  # written whole before it marks the recording done
    except Exception as exc:  # noqa: BLE001 - every failure becomes this recording's error
        from ..errors import user_errors

        msg = str(exc) if isinstance(exc, user_errors()) else f"{type(exc).__name__}: {exc}"
        row.update(
            status="error",
            error=" ".join(msg.split()),
            samples=None,
            days=0,
            issues=None,
            seconds=round(time.perf_counter() - t0, 3),
        )
        (out / "error.txt").write_text(msg + "\n\n" + traceback.format_exc())
    return row
