"""The analysis report of one stream: a `Session` (decode → calibrate → estimate → analyse →
rules) fed in blocks, its outputs collected (`ReportCollector`: the analysis rows, days, fall
events and alerts — never the samples), then tables (CSV + Parquet) with the data dictionary,
`analysis.json` and the patient report (`present.report.render_report`: report.html with
report_files/, report.pdf on request), written by `write_report`.

Memory is that of the analysis rows (epochs, bouts, days), not of the samples: a week at
100 Hz is reported in a few hundred MB (`kinetrack bench week`).

- `report_recording(path, out)`: a recording directory, streamed chunk by chunk.
- `build_report(out, time_s, acc, gyr, ...)`: arrays in memory (a simulation, a notebook).
"""

from __future__ import annotations

import itertools
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import clipped
from ..errors import KinetrackError
from .summary import person_summary, write_tables

# Samples per block fed to the session from arrays or a recording's table.
FEED_ROWS = 65536


def fall_events(time_s, acc_m_s2, gyr_rad_s) -> tuple[list[dict], str | None]:
    """Fall / long-lie events of the shipped detector over arrays; (events, problem) — a
    missing model is reported, not fatal (the rest of a report does not depend on it)."""
    try:
        from .falls import detect_falls

        return [dict(e) for e in detect_falls(time_s, acc_m_s2, gyr_rad_s).events], None
    except Exception as exc:  # noqa: BLE001 - any failure of the optional stage is reported
        return [], f"fall detection unavailable: {exc}"


def clip_fractions(acc_m_s2, gyr_rad_s, acc_range_m_s2: float | None, gyr_range_rad_s: float | None) -> dict:
    """Fraction of samples at the measurement range per channel (what the hardware cannot
    capture), for arrays in memory; a session counts the same as it goes (`qc`)."""
    out = {}
    for name, x, r in (("acc", acc_m_s2, acc_range_m_s2), ("gyr", gyr_rad_s, gyr_range_rad_s)):
        if r:
            frac = clipped(x, r).mean(axis=0)
            for i, ax in enumerate("xyz"):
                out[f"clip_fraction_{name}_{ax}"] = float(frac[i])
    return out


class ReportCollector:
    """What a report keeps of a session's outputs: analysis rows, days, events, alerts."""

    def __init__(self) -> None:
        self.pieces: list = []
        self.days: list[dict] = []
        self.events: list[dict] = []
        self.alerts: list[dict] = []
        self.qc: dict = {}
        self.samples = 0
        self.sleep: list[dict] = []  # sleep epochs as the session completed them

    def add(self, out) -> None:
        if out.activity is not None:
            self.pieces.append(out.activity)
        self.days.extend(out.days)
        self.events.extend(out.events)
        self.alerts.extend(a.to_dict() for a in out.alerts)
        self.qc = out.qc
        self.samples += 0 if out.samples is None else len(out.samples)
        if out.sleep is not None:
            self.sleep.append(out.sleep)

    def sleep_epochs(self) -> dict | None:
        """The recording's sleep epochs (`render_report(sleep_epochs=...)`), None without any."""
        from ..session.output import SessionOutput

        return SessionOutput.merge_sleep(self.sleep)

    def result(self, params: dict):
        from ..session.output import ActivityPiece

        piece = ActivityPiece.concat(self.pieces)
        if piece is None or not len(piece.enmo.get("start_s", ())):
            raise KinetrackError("no samples to analyse")
        return piece.result(params)


def run_session(session, blocks) -> ReportCollector:
    """Feed `blocks` ((time_s, acc, gyr) tuples, or bytes) to the session, then finish it."""
    col = ReportCollector()
    for blk in blocks:
        col.add(
            session.feed_bytes(blk)
            if isinstance(blk, (bytes, bytearray, memoryview))
            else session.feed_samples(*blk, drop_unordered=True)
        )
    col.add(session.finish())
    return col


def session_qc(session_qc: dict) -> dict:
    """The report's QC of a session's counters: clipping per channel, dropped samples, falls."""
    qc = {k: v for k, v in session_qc.items() if k.startswith("clip_fraction_")}
    if session_qc.get("samples_dropped_time"):
        qc["samples_dropped_time"] = session_qc["samples_dropped_time"]
    if "falls" in session_qc:
        qc["falls"] = session_qc["falls"]
    return qc


def session_clock(settings):
    """The clock a session cut its days with (`SessionSettings` tz / start_utc)."""
    from ..timebase import Clock

    return Clock(settings.start_utc, settings.tz) if settings.start_utc is not None else Clock(None, settings.tz)


def recording_start_utc(meta: dict, first_time_s: float):
    """The instant of device time 0 of a recording: meta.json's start_time_utc (when the
    recorder received the first sample) less the first sample's device time; None without it."""
    from datetime import datetime, timedelta

    text = meta.get("start_time_utc")
    if not isinstance(text, str):
        return None
    try:
        start = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        return None
    if start.tzinfo is None:
        return None
    return start - timedelta(seconds=float(first_time_s))


def write_report(
    out_dir,
    col: ReportCollector,
    params: dict,
    title: str,
    qc: dict,
    day_offset_s: float = 0.0,
    html_report: bool = True,
    timings: dict | None = None,
    *,
    clock=None,
    meta: dict | None = None,
    placement: str | None = "lower_back",
    pdf: bool = False,
) -> dict[str, Any]:
    """Tables, analysis.json and the patient report of collected session outputs. The renderer
    gets only analysis results: ActivityResult, days, person, events, alerts, QC, the sleep
    epochs and the clock. `clock` (`timebase.Clock`) must be the one the session cut its days
    with (`session_clock`); default: the recording clock with days `day_offset_s` after local
    midnight at time 0. `pdf`: also print report.pdf (headless Chromium, when installed)."""
    t0 = time.perf_counter()
    return write_results(
        out_dir,
        col.result(params),
        col.days,
        col.events,
        col.alerts,
        title,
        qc,
        day_offset_s,
        html_report,
        timings,
        sleep_epochs=col.sleep_epochs(),
        clock=clock,
        meta=meta,
        placement=placement,
        pdf=pdf,
        t0=t0,
    )


def write_results(
    out_dir,
    result,
    days: list[dict],
    events: list[dict],
    alerts: list[dict],
    title: str,
    qc: dict,
    day_offset_s: float = 0.0,
    html_report: bool = True,
    timings: dict | None = None,
    *,
    sleep_epochs: dict | None = None,
    clock=None,
    meta: dict | None = None,
    placement: str | None = "lower_back",
    pdf: bool = False,
    t0: float | None = None,
) -> dict[str, Any]:
    """`write_report` of analysis results however they were made (an `ActivityResult`, the
    daily rows, fall events, alert dicts, sleep epochs): tables, analysis.json, the patient
    report (`present.report.render_report`)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter() if t0 is None else t0
    # Fall alerts come out as soon as detected, the others once settled: time order here.
    alerts = sorted(alerts, key=lambda a: a["time_s"])
    person = person_summary(days)
    bouts = [
        {k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in result.bouts.items()}
        for i in range(len(result.bouts["start_s"]))
    ]
    tr = result.transitions
    transitions = [
        {"start_s": float(a), "end_s": float(b), "from": int(f), "to": int(t)}
        for a, b, f, t in zip(tr["start_s"], tr["end_s"], tr["from"], tr["to"])
    ]
    ev_rows = [
        {"kind": str(e.get("kind")), "time_s": float(e["time_s"]), "probability": float(e.get("probability", np.nan))}
        for e in events
    ]
    files = write_tables(
        out,
        days,
        person,
        {
            "walking_bouts": bouts,
            "transitions": transitions,
            "events": ev_rows,
            "alerts": [{k: (json.dumps(v) if isinstance(v, dict) else v) for k, v in a.items()} for a in alerts],
        },
    )
    pdf_problem, nights = None, []
    if html_report:
        from ..present.report.render import ASSETS_DIR, render_report
        from ..timebase import Clock

        clock = clock if clock is not None else Clock(None, "UTC", day_offset_s)
        t_end = max(
            [float(np.max(result.enmo["start_s"], initial=0.0)), float(np.max(result.posture["start_s"], initial=0.0))]
        )
        # Session day d starts at the d-th local midnight from the one at or before time 0.
        midnights_s = clock.midnights(0.0, t_end)
        rendered = render_report(
            out,
            result,
            days,
            person,
            events,
            alerts,
            qc,
            meta,
            sleep_epochs=sleep_epochs,
            clock=clock,
            midnights_s=midnights_s,
            placement=placement,
            title=title,
            exports=list(files),
            pdf=pdf,
        )
        files.append(rendered["html"].name)
        nights = rendered["nights"]
        files += sorted(f"{ASSETS_DIR}/{p.name}" for p in (out / ASSETS_DIR).iterdir())
        if rendered["pdf"] is not None:
            files.append(rendered["pdf"].name)
        elif pdf:
            pdf_problem = rendered["pdf_problem"]
    timings = dict(timings or {})
    timings["write_s"] = time.perf_counter() - t0
    doc = {"qc": qc, "timings": timings, "params": result.params, "files": files}
    if pdf_problem:
        doc["pdf_problem"] = pdf_problem
    (out / "analysis.json").write_text(json.dumps(doc, indent=1, default=str))
    return {
        "result": result,
        "days": days,
        "person": person,
        "events": events,
        "alerts": alerts,
        "files": files,
        "qc": qc,
        "timings": timings,
        "nights": nights,
    }


def build_report(
    out_dir,
    time_s,
    acc_m_s2,
    gyr_rad_s,
    quat=None,
    title: str = "kinetrack report",
    upright_axis=(0.0, 0.0, 1.0),
    qc: dict | None = None,
    day_offset_s: float = 0.0,
    with_falls: bool = True,
    html_report: bool = True,
    acc_range_m_s2: float | None = None,
    placement: str | None = "lower_back",
    pdf: bool = False,
) -> dict[str, Any]:
    """The report of calibrated arrays in memory, through a Session fed in blocks (its
    orientation filter, analysis, fall detector and rules). `quat` must be None: the session
    estimates orientation itself. `day_offset_s`: seconds after local midnight at time 0."""
    if quat is not None:
        raise KinetrackError("build_report estimates orientation in its session; pass quat=None")
    from ..session import Session, SessionSettings

    t0 = time.perf_counter()
    settings = SessionSettings(
        placement=placement,
        upright_axis=tuple(upright_axis),
        with_falls=with_falls,
        ranges_from_profile=False,
        acc_range_m_s2=acc_range_m_s2,
        start_utc=_start_for_offset(day_offset_s),
    )
    session = Session("modern-imu", settings)
    t, a, g = (np.asarray(x, np.float64) for x in (time_s, acc_m_s2, gyr_rad_s))
    blocks = ((t[i : i + FEED_ROWS], a[i : i + FEED_ROWS], g[i : i + FEED_ROWS]) for i in range(0, len(t), FEED_ROWS))
    col = run_session(session, blocks)
    qc = {**dict(qc or {}), **{k: v for k, v in session_qc(col.qc).items() if k == "falls"}}
    timings = {"session_s": time.perf_counter() - t0}
    return write_report(
        out_dir,
        col,
        session.analysis_params,
        title,
        qc,
        day_offset_s,
        html_report,
        timings,
        placement=placement,
        pdf=pdf,
    )


def _start_for_offset(day_offset_s: float):
    """A UTC start instant whose time of day is `day_offset_s` (days cut at UTC midnight),
    or None for 0 (the recording clock)."""
    if not day_offset_s:
        return None
    from datetime import datetime, timedelta, timezone

    return datetime(2000, 1, 1, tzinfo=timezone.utc) + timedelta(seconds=float(day_offset_s) % 86400.0)


def _bytes_qc(path: Path) -> dict[str, Any]:
    """The recording's QC as its bytes say it (decoder counters, manifest check, truncation),
    for a recording directory with raw.bin; {} otherwise."""
    if not (path / "raw.bin").is_file():
        return {}
    from ..io.recording_chunks import recording_qc

    rq = recording_qc(path)
    return {k: rq[k] for k in ("decoder", "integrity", "samples_source", "truncated") if k in rq}


def report_recording(
    recording,
    out,
    upright_axis=(0.0, 0.0, 1.0),
    with_falls: bool = True,
    title: str | None = None,
    chunk_rows: int = FEED_ROWS,
    tz: str | None = None,
    pdf: bool = False,
    progress=None,
) -> dict[str, Any]:
    """The analysis report (tables, data dictionary, report.html) of a recording directory,
    its samples streamed chunk by chunk through a Session with the recording's device
    profile and placement; QC with the clipping fraction per channel against the profile's
    ranges. Days are cut at local midnights of `tz` (default meta.json's "tz", else UTC) from
    meta.json's start_time_utc; without a start time, every 86,400 s of device time.
    `progress(n)` is called with each block's number of samples as it is fed."""
    from ..estimate.recording_arrays import arrays_from_table, open_recording_checks
    from ..io.recording_chunks import iter_samples, open_meta
    from ..session import Session, SessionSettings

    path = Path(recording)
    open_recording_checks(path)
    meta, _ = open_meta(path)
    t0 = time.perf_counter()
    profile = meta.get("profile") if isinstance(meta.get("profile"), dict) else "thesis-nelson2005"
    placement = meta.get("placement") if isinstance(meta.get("placement"), str) else None
    from ..session.settings import known_placements

    if placement is not None and placement.lower() not in known_placements():
        placement = None  # an unknown placement is analysed like one not given

    def blocks():
        for table in iter_samples(path, chunk_rows):
            arr = arrays_from_table(table, meta)
            yield arr.time_s, arr.acc_m_s2, arr.gyr_rad_s
            if progress is not None:
                progress(len(arr.time_s))

    feed = blocks()
    first = next(feed, None)
    zone = tz or (meta.get("tz") if isinstance(meta.get("tz"), str) else None) or "UTC"
    start_utc = recording_start_utc(meta, first[0][0]) if first is not None and len(first[0]) else None
    # The person, for step lengths: meta.json's sensor_height_m / height_m (m) when given.
    person = {k: float(meta[k]) for k in ("sensor_height_m", "height_m") if type(meta.get(k)) in (int, float)}
    settings = SessionSettings(
        placement=placement,
        upright_axis=tuple(upright_axis),
        with_falls=with_falls,
        tz=zone,
        start_utc=start_utc,
        **person,
    )
    session = Session(profile, settings)
    col = run_session(session, itertools.chain([] if first is None else [first], feed))
    if col.samples < 10:
        raise KinetrackError(f"{recording}: too few samples to report ({col.samples})")
    qc = {"source": str(recording), **session_qc(col.qc), **_bytes_qc(path)}
    timings = {"session_s": time.perf_counter() - t0}
    return write_report(
        out,
        col,
        session.analysis_params,
        title or f"kinetrack report: {path.name}",
        qc,
        session.day_offset_s,
        True,
        timings,
        clock=session_clock(settings),
        meta=meta,
        placement=placement,
        pdf=pdf,
    )
