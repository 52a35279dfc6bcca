"""API endpoints the clinician web app needs beyond the core v1 API (API.md), under /api/v1:

- `GET /web/today` — per visible patient, today's wear time and hourly mean ENMO in the
  patient's local hours (the patient list's sparkline), from the stored 5-s ENMO epochs,
  aggregated in SQL (one query per time zone among the patients).
- `GET /patients/{pid}/trends` — daily figures with the patient's own baseline: the core's
  change detector (`analyse.baseline.detect_changes`, `_core.ChangeDetector`) run over the
  stored daily summaries; its baseline location and robust scale give the band shown.

Access and audit as in the rest of the API: a patient the caller may not see answers 404 and
every read of patient data is audited. `kinetrack.serve.web.mount` includes this router."""

from __future__ import annotations

import math
import time
from datetime import datetime, timedelta
from zoneinfo import ZoneInfo

import numpy as np
from fastapi import APIRouter, Depends, Request
from sqlalchemy import JSON, Integer, and_, case, cast, func, select, type_coerce

from .routes.deps import audit, current_user, svc, visible_patient
from .storage import schema

router = APIRouter(tags=["web app"])

# Daily metric (DailySummary column or a sum of columns) -> label, unit, direction of a worrying
# change for the change detector (-1 decline, +1 increase).
TREND_METRICS: dict[str, tuple[tuple[str, ...], str, str, int]] = {
    "steps": (("steps",), "Steps", "steps/day", -1),
    "upright_h": (("standing_h", "upright_moving_h"), "Time upright", "h", -1),
    "lying_h": (("lying_h",), "Time lying", "h", +1),
    "walking_speed": (("ws_all_avg",), "Walking speed", "m/s", -1),
    "cadence": (("cadence_all_avg",), "Cadence", "steps/min", -1),
    "sit_to_stand": (("sit_to_stand",), "Sit-to-stand transitions", "per day", -1),
    "night_activity": (("night_enmo_mg",), "Night activity (00–06 h)", "mg", +1),
}
BAND_SD = 2.0  # the band drawn: baseline location ± BAND_SD robust SD (the detector's scale)
TODAY_CACHE_S = 20.0  # the patient list re-reads at most this often per user


def _metric_value(row: dict, cols: tuple[str, ...]) -> float:
    vals = [row.get(c) for c in cols]
    if any(v is None or (isinstance(v, float) and not math.isfinite(v)) for v in vals):
        return float("nan")
    return float(sum(vals))


@router.get("/patients/{pid}/trends")
def trends(pid: str, request: Request, user: dict = Depends(current_user)) -> dict:
    """Daily figures of one patient, oldest first, against the baseline of the first valid days."""
    from .. import _core

    s = svc(request)
    visible_patient(s, user, pid)
    rows, cursor = [], None
    while True:
        page = s.storage.list_days(pid, None, None, cursor, 1000)
        rows += page.items
        cursor = page.next_cursor
        if cursor is None:
            break
    audit(s, user, "patient.trends", pid, days=len(rows))
    days = [r["day"] for r in rows]
    data = [r["data"] for r in rows]
    metrics = []
    baseline_days = None
    for name, (cols, label, unit, direction) in TREND_METRICS.items():
        values = np.array(
            [_metric_value(d, cols) if d.get("valid_day", True) else float("nan") for d in data], np.float64
        )
        det = _core.ChangeDetector(direction=direction)
        baseline_days = det.params()["baseline_days"]
        out = det.run(values)
        state = det.get_state()
        loc, scale = state.get("location"), state.get("scale")
        metrics.append(
            {
                "name": name,
                "label": label,
                "unit": unit,
                "direction": direction,
                "days": days,
                "values": [None if not math.isfinite(v) else float(v) for v in values],
                "z": [None if not math.isfinite(v) else float(v) for v in out["z"]],
                "alarm": [bool(a) for a in out["alarm"]],
                "location": None if loc is None else float(loc),
                "scale": None if scale is None else float(scale),
                "band_low": None if loc is None else float(loc - BAND_SD * scale),
                "band_high": None if loc is None else float(loc + BAND_SD * scale),
            }
        )
    return {"patient_id": pid, "baseline_days": baseline_days, "band_sd": BAND_SD, "metrics": metrics}


def _local_midnight_utc(tz: str, now: float) -> float:
    local = datetime.fromtimestamp(now, ZoneInfo(tz))
    midnight = local.replace(hour=0, minute=0, second=0, microsecond=0)
    return midnight.timestamp()


def _hours_in_day(tz: str, midnight: float) -> int:
    zone = ZoneInfo(tz)
    start = datetime.fromtimestamp(midnight, zone)
    nxt = (start + timedelta(days=1, hours=2)).replace(hour=0, minute=0, second=0, microsecond=0)
    return round((nxt.timestamp() - midnight) / 3600.0)


def _today(storage, patients: list[dict], now: float) -> dict[str, dict]:
    """pid -> {"wear_s", "enmo_hourly_mg": [per local hour, None without worn epochs]}."""
    e = schema.epochs
    # The epoch's data is JSON text: PostgreSQL needs a cast to JSON, SQLite's JSON functions read text.
    doc = cast(e.c.data, JSON) if storage.dialect == "postgresql" else type_coerce(e.c.data, JSON)
    enmo = doc["enmo_mg"].as_float()
    nonwear = doc["nonwear"].as_boolean()
    by_tz: dict[str, list[str]] = {}
    for p in patients:
        by_tz.setdefault(p["tz"] or "UTC", []).append(p["id"])
    out: dict[str, dict] = {}
    with storage.engine.connect() as c:
        for tz, ids in by_tz.items():
            midnight = _local_midnight_utc(tz, now)
            n_hours = _hours_in_day(tz, midnight)
            for pid in ids:
                out[pid] = {"wear_s": 0.0, "enmo_hourly_mg": [None] * n_hours, "day_start": midnight}
            worn = nonwear.is_not(True)
            hour = cast(func.floor((e.c.time_utc - midnight) / 3600.0), Integer).label("hour")
            stmt = (
                select(
                    e.c.patient_id,
                    hour,
                    func.sum(case((worn, e.c.epoch_s), else_=0.0)).label("wear_s"),
                    func.sum(case((worn, enmo * e.c.epoch_s), else_=0.0)).label("enmo_x_s"),
                )
                .where(and_(e.c.kind == "enmo_epoch", e.c.patient_id.in_(ids), e.c.time_utc >= midnight))
                .group_by(e.c.patient_id, hour)
            )
            for pid, h, wear_s, enmo_x_s in c.execute(stmt):
                row = out[pid]
                if h is None or not 0 <= int(h) < n_hours:
                    continue
                row["wear_s"] += float(wear_s or 0.0)
                if wear_s and enmo_x_s is not None:
                    row["enmo_hourly_mg"][int(h)] = float(enmo_x_s) / float(wear_s)
    return out


_today_cache: dict[str, tuple[float, dict]] = {}


@router.get("/web/today")
def today(request: Request, user: dict = Depends(current_user)) -> dict:
    """Today's wear time and hourly activity of every patient the caller may see (local days)."""
    s = svc(request)
    key = user["username"]
    now = time.time()
    hit = _today_cache.get(key)
    if hit is not None and now - hit[0] < TODAY_CACHE_S:
        return hit[1]
    visible_to = None if user["role"] == "admin" else user["username"]
    patients, cursor = [], None
    while True:
        page = s.storage.list_patients(visible_to, None, cursor, 1000)
        patients += page.items
        cursor = page.next_cursor
        if cursor is None:
            break
    summary = _today(s.storage, patients, now)
    audit(s, user, "patients.today", None, count=len(patients))
    body = {"items": [{"patient_id": pid, **v} for pid, v in summary.items()], "at": now}
    _today_cache[key] = (now, body)
    return body
