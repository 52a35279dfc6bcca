"""FHIR R4 export of a patient's daily figures: a `transaction` Bundle of Observations (steps per
day, steps per walking bout, sleep duration, time upright / lying / sitting, walking speed,
sit-to-stand count), the sensor and gateway as `Device`s, and alerts as `DetectedIssue`s (a fall
also as a `Flag`). Resources are plain JSON dicts; the tests validate them with `fhir.resources`.

Every resource carries a stable `identifier` (patient, measure, interval) and its entry a
conditional create (`If-None-Exist: identifier=system|value`), so posting the same export twice
creates nothing new on the server. `fullUrl`s are `urn:uuid`s derived from the identifier, so a
re-export is byte-identical. Codes: LOINC where LOINC has the measure, else the kinetrack code
system `KINETRACK_CODE_SYSTEM` (docs/fhir.md lists every code and why)."""

from __future__ import annotations

import json
import math
import uuid
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Any
from zoneinfo import ZoneInfo

from ..errors import KinetrackError

LOINC = "http://loinc.org"
UCUM = "http://unitsofmeasure.org"
OBS_CATEGORY = "http://terminology.hl7.org/CodeSystem/observation-category"
FLAG_CATEGORY = "http://terminology.hl7.org/CodeSystem/flag-category"
DATA_ABSENT = "http://terminology.hl7.org/CodeSystem/data-absent-reason"
KINETRACK_CODE_SYSTEM = "urn:kinetrack:fhir:code"
ID_SYSTEM = "urn:kinetrack:fhir:id"  # identifier system of every exported resource
PATIENT_ID_SYSTEM = "urn:kinetrack:patient"
DEVICE_ID_SYSTEM = "urn:kinetrack:device"
_UUID_NS = uuid.UUID("7a0e4c2e-3f1b-5d2a-9c4e-6b1d2f3a4c5e")  # namespace of the fullUrl uuids
DAY_S = 86400.0


@dataclass(frozen=True)
class Measure:
    """One daily-table column exported as one Observation per day."""

    column: str  # daily-table column(s); several are summed
    system: str
    code: str
    display: str
    unit: str  # UCUM code
    scale: float = 1.0  # column unit -> `unit`


# The registry of exported daily measures (one definition; docs/fhir.md mirrors it).
DAILY_MEASURES: dict[str, Measure] = {
    "steps_day": Measure("steps", LOINC, "41950-7", "Number of steps in 24 hour Measured", "{steps}"),
    "sleep_duration": Measure("sleep_h", LOINC, "93832-4", "Sleep duration", "h"),
    "time_upright": Measure(
        "standing_h+upright_moving_h", KINETRACK_CODE_SYSTEM, "time-upright", "Time upright in 24 hour", "h"
    ),
    "time_lying": Measure("lying_h", KINETRACK_CODE_SYSTEM, "time-lying", "Time lying in 24 hour", "h"),
    "time_sitting": Measure("sitting_h", KINETRACK_CODE_SYSTEM, "time-sitting", "Time sitting in 24 hour", "h"),
    "walking_speed": Measure(
        "ws_all_avg", KINETRACK_CODE_SYSTEM, "walking-speed", "Mean walking speed over walking bouts in 24 hour", "m/s"
    ),
    "sit_to_stand": Measure(
        "sit_to_stand", KINETRACK_CODE_SYSTEM, "sit-to-stand-count", "Sit-to-stand transitions in 24 hour", "1"
    ),
}
BOUT_STEPS = Measure("n_steps", LOINC, "55423-8", "Number of steps in unspecified time Pedometer", "{steps}")
FALL_RULES = frozenset({"fall", "long_lie"})  # alerts that also raise a Flag on the patient's record
_SEVERITY = {"urgent": "high", "warning": "moderate", "info": "low"}


@dataclass(frozen=True)
class DeviceInfo:
    """The sensor or the gateway as the export names it."""

    id: str  # kinetrack device id (stable; the Device's identifier)
    name: str
    kind: str  # "sensor" or "gateway"
    model: str = ""
    version: str = ""


@dataclass(frozen=True)
class ExportInput:
    """What one export needs: the report's tables and how to place them in time and on a patient."""

    patient: str  # kinetrack patient id, or a FHIR reference ("Patient/123")
    start: datetime  # recording time_s = 0, timezone-aware (its offset gives local midnight)
    days: list[dict]
    bouts: list[dict]
    alerts: list[dict]
    sensor: DeviceInfo
    gateway: DeviceInfo | None = None
    # Seconds after local midnight at time_s = 0, as the report's days were cut (summary.py);
    # None: the start's own local time of day.
    day_offset_s: float | None = None
    # The patient's IANA zone: day d is the local calendar day d after the start's local date,
    # from one local midnight to the next (23 or 25 h across a daylight-saving change). Without
    # it, days are 24-h periods from the start offset's midnight.
    tz: str | None = None


def _iso(t: datetime) -> str:
    return t.isoformat(timespec="milliseconds")


def _uuid(identifier: str) -> str:
    return f"urn:uuid:{uuid.uuid5(_UUID_NS, identifier)}"


def _finite(v: Any) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _patient_ref(patient: str) -> dict:
    if "/" in patient or "?" in patient:
        return {"reference": patient}
    return {"reference": f"Patient?identifier={PATIENT_ID_SYSTEM}|{patient}"}


def _patient_key(patient: str) -> str:
    return patient.replace("/", "-").replace("?", "-").replace("|", "-")


def _entry(resource: dict, ident: str) -> dict:
    rtype = resource["resourceType"]
    return {
        "fullUrl": _uuid(ident),
        "resource": resource,
        "request": {"method": "POST", "url": rtype, "ifNoneExist": f"identifier={ID_SYSTEM}|{ident}"},
    }


def _device(dev: DeviceInfo, parent_url: str | None) -> tuple[dict, str]:
    ident = f"device/{dev.id}"
    res: dict[str, Any] = {
        "resourceType": "Device",
        "identifier": [{"system": ID_SYSTEM, "value": ident}, {"system": DEVICE_ID_SYSTEM, "value": dev.id}],
        "status": "active",
        "manufacturer": "kinetrack",
        "deviceName": [{"name": dev.name, "type": "user-friendly-name"}],
        "type": {"coding": [{"system": KINETRACK_CODE_SYSTEM, "code": f"device-{dev.kind}", "display": dev.kind}]},
    }
    if dev.model:
        res["modelNumber"] = dev.model
    if dev.version:
        res["version"] = [{"value": dev.version}]
    if parent_url:
        res["parent"] = {"reference": parent_url}
    return res, ident


def _quantity(value: float, m: Measure) -> dict:
    q: dict[str, Any] = {"value": value, "system": UCUM, "code": m.unit}
    q["unit"] = {"{steps}": "steps", "1": "count"}.get(m.unit, m.unit)
    return q


def _observation(
    ident: str, m: Measure, value: float | None, start: datetime, end: datetime, patient: str, device_url: str
) -> dict:
    res: dict[str, Any] = {
        "resourceType": "Observation",
        "identifier": [{"system": ID_SYSTEM, "value": ident}],
        "status": "final",
        "category": [{"coding": [{"system": OBS_CATEGORY, "code": "activity", "display": "Activity"}]}],
        "code": {"coding": [{"system": m.system, "code": m.code, "display": m.display}], "text": m.display},
        "subject": _patient_ref(patient),
        "effectivePeriod": {"start": _iso(start), "end": _iso(end)},
        "device": {"reference": device_url},
    }
    if value is None:
        res["dataAbsentReason"] = {"coding": [{"system": DATA_ABSENT, "code": "unknown", "display": "Unknown"}]}
    else:
        res["valueQuantity"] = _quantity(value, m)
    return res


def _day_value(row: Mapping, m: Measure) -> tuple[bool, float | None]:
    """(column present, value or None when not finite)."""
    cols = m.column.split("+")
    if any(c not in row for c in cols):
        return False, None
    vals = [_finite(row[c]) for c in cols]
    if any(v is None for v in vals):
        return True, None
    return True, sum(vals) * m.scale  # type: ignore[arg-type]


def _alert_resources(a: Mapping, when: datetime, patient: str, sensor_url: str, pkey: str) -> list[dict]:
    rule = str(a.get("rule", "alert"))
    key = f"{pkey}/alert/{rule}/{_iso(when)}"  # the alert idempotency key: patient, rule, event time
    severity = _SEVERITY.get(str(a.get("severity", "")), "moderate")
    message = str(a.get("message") or rule)
    issue = {
        "resourceType": "DetectedIssue",
        "identifier": [{"system": ID_SYSTEM, "value": key}],
        "status": "preliminary",
        "code": {"coding": [{"system": KINETRACK_CODE_SYSTEM, "code": f"alert-{rule}", "display": message}]},
        "severity": severity,
        "patient": _patient_ref(patient),
        "identifiedDateTime": _iso(when),
        "author": {"reference": sensor_url},
        "detail": message,
    }
    out = [_entry(issue, key)]
    if rule in FALL_RULES:
        flag_key = f"{key}/flag"
        flag = {
            "resourceType": "Flag",
            "identifier": [{"system": ID_SYSTEM, "value": flag_key}],
            "status": "active",
            "category": [{"coding": [{"system": FLAG_CATEGORY, "code": "safety", "display": "Safety"}]}],
            "code": {"coding": [{"system": KINETRACK_CODE_SYSTEM, "code": f"alert-{rule}", "display": message}]},
            "subject": _patient_ref(patient),
            "period": {"start": _iso(when)},
            "author": {"reference": sensor_url},
        }
        out.append(_entry(flag, flag_key))
    return out


def build_bundle(inp: ExportInput) -> dict:
    """The transaction Bundle of one export (deterministic: same input, same bytes)."""
    if inp.start.tzinfo is None:
        raise KinetrackError("the recording start must carry a timezone offset (e.g. 2026-03-01T08:00:00+01:00)")
    start = inp.start
    if inp.tz is not None:
        from datetime import time as _time

        from ..timebase import check_zone

        check_zone(inp.tz)
        zone = ZoneInfo(inp.tz)
        date0 = start.astimezone(zone).date()

        def day_bounds(d: int) -> tuple[datetime, datetime]:
            a, b = (datetime.combine(date0 + timedelta(days=k), _time(0), tzinfo=zone) for k in (d, d + 1))
            return a, b
    else:
        if inp.day_offset_s is None:
            midnight = start.replace(hour=0, minute=0, second=0, microsecond=0)
        else:
            midnight = start - timedelta(seconds=float(inp.day_offset_s))

        def day_bounds(d: int) -> tuple[datetime, datetime]:
            return midnight + timedelta(days=d), midnight + timedelta(days=d + 1)

    days = []
    for row in inp.days:
        if "day" not in row:
            raise KinetrackError("daily table has no 'day' column")
        d0, d1 = day_bounds(int(row["day"]))
        days.append((d0, d1, row))
    bouts = []
    for b in inp.bouts:
        t0, t1 = _finite(b.get("start_s")), _finite(b.get("end_s"))
        if t0 is None or t1 is None or t1 < t0:
            raise KinetrackError(f"walking bout with start_s={b.get('start_s')} end_s={b.get('end_s')}")
        bouts.append((start + timedelta(seconds=t0), start + timedelta(seconds=t1), _finite(b.get("n_steps"))))
    alerts = []
    for a in inp.alerts:
        t_s = _finite(a.get("time_s"))
        if t_s is None:
            raise KinetrackError(f"alert {a.get('rule')!r} has no finite time_s")
        alerts.append((start + timedelta(seconds=t_s), a))
    return bundle_from_records(inp.patient, days, bouts, alerts, inp.sensor, inp.gateway)


def bundle_from_records(
    patient: str,
    days: list[tuple[datetime, datetime, Mapping]],
    bouts: list[tuple[datetime, datetime, float | None]],
    alerts: list[tuple[datetime, Mapping]],
    sensor: DeviceInfo,
    gateway: DeviceInfo | None = None,
) -> dict:
    """The transaction Bundle from records already placed in time: (day start, day end, daily
    row), (bout start, bout end, steps) and (event time, alert row); times timezone-aware."""
    pkey = _patient_key(patient)
    entries: list[dict] = []
    gw_url = None
    if gateway is not None:
        gw, gw_ident = _device(gateway, None)
        entries.append(_entry(gw, gw_ident))
        gw_url = entries[-1]["fullUrl"]
    dev, s_ident = _device(sensor, gw_url)
    entries.append(_entry(dev, s_ident))
    sensor_url = entries[-1]["fullUrl"]
    for d0, d1, row in days:
        for key, m in DAILY_MEASURES.items():
            present, value = _day_value(row, m)
            if not present:
                continue
            ident = f"{pkey}/{key}/{d0.date().isoformat()}"
            entries.append(_entry(_observation(ident, m, value, d0, d1, patient, sensor_url), ident))
    for b0, b1, steps in bouts:
        ident = f"{pkey}/steps_bout/{_iso(b0)}"
        entries.append(_entry(_observation(ident, BOUT_STEPS, steps, b0, b1, patient, sensor_url), ident))
    for when, a in alerts:
        entries.extend(_alert_resources(a, when, patient, sensor_url, pkey))
    return {"resourceType": "Bundle", "type": "transaction", "entry": entries}


def as_searchset(bundle: Mapping, base_url: str, types: set[str] | None = None) -> dict:
    """The same resources as a read-only `searchset` Bundle (ids from the stable identifiers;
    references between them rewritten from urn:uuid to Type/id)."""
    ids = {e["fullUrl"]: f"{e['resource']['resourceType']}/{e['fullUrl'].rsplit(':', 1)[1]}" for e in bundle["entry"]}
    out = []
    for e in bundle["entry"]:
        res = e["resource"]
        if types is not None and res["resourceType"] not in types:
            continue
        text = json.dumps(res)
        for urn, ref in ids.items():
            text = text.replace(f'"{urn}"', f'"{ref}"')
        res = json.loads(text)
        res["id"] = ids[e["fullUrl"]].split("/", 1)[1]
        out.append(
            {"fullUrl": f"{base_url.rstrip('/')}/{ids[e['fullUrl']]}", "resource": res, "search": {"mode": "match"}}
        )
    return {"resourceType": "Bundle", "type": "searchset", "total": len(out), "entry": out}


# --- reading a report folder -------------------------------------------------------------------


def _table(folder: Path, name: str) -> list[dict]:
    pq_path, csv_path = folder / f"{name}.parquet", folder / f"{name}.csv"
    if pq_path.exists():
        import pyarrow.parquet as pq

        return pq.read_table(pq_path).to_pylist()
    if csv_path.exists():
        import pyarrow.csv as pcsv

        return pcsv.read_csv(csv_path).to_pylist()
    return []


def read_report(folder) -> tuple[list[dict], list[dict], list[dict]]:
    """(daily rows, walking bouts, alerts) of a `kinetrack report` output folder."""
    folder = Path(folder)
    if not folder.is_dir():
        raise KinetrackError(f"{folder} is not a report folder")
    days = _table(folder, "daily")
    if not days:
        raise KinetrackError(f"{folder} has no daily table (daily.parquet or daily.csv): run `kinetrack report` first")
    alerts = _table(folder, "alerts")
    for a in alerts:
        if isinstance(a.get("data"), str):
            try:
                a["data"] = json.loads(a["data"])
            except ValueError:
                pass
    return days, _table(folder, "walking_bouts"), alerts


def parse_start(text: str) -> datetime:
    try:
        t = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise KinetrackError(f"start {text!r} is not an ISO 8601 date-time") from None
    if t.tzinfo is None:
        raise KinetrackError(f"start {text!r} has no timezone offset (add +01:00 or Z)")
    return t


def recording_start(folder) -> datetime | None:
    """`start_time_utc` of the recording a report folder came from, when its meta.json is there."""
    for p in (Path(folder) / "meta.json", Path(folder).parent / "meta.json"):
        if p.exists():
            try:
                v = json.loads(p.read_text()).get("start_time_utc")
            except ValueError:
                continue
            if v:
                return parse_start(str(v)).astimezone(timezone.utc)
    return None


def resources(bundle: Mapping) -> Iterable[dict]:
    return (e["resource"] for e in bundle.get("entry", []))


# --- posting to a FHIR server ------------------------------------------------------------------


def post_bundle(base_url: str, bundle: Mapping, timeout_s: float = 30.0, token: str | None = None) -> dict:
    """POST the transaction to a FHIR server's base URL; returns its transaction-response Bundle.
    A refusal raises `KinetrackError` naming the HTTP status and the server's first issue."""
    import urllib.error
    import urllib.request

    if not base_url.startswith(("http://", "https://")):
        raise KinetrackError(f"FHIR server URL must be http(s)://, got {base_url!r}")
    body = json.dumps(bundle, separators=(",", ":")).encode()
    headers = {"Content-Type": "application/fhir+json", "Accept": "application/fhir+json"}
    if token:
        headers["Authorization"] = f"Bearer {token}"
    req = urllib.request.Request(base_url.rstrip("/"), data=body, headers=headers, method="POST")
    try:
        with urllib.request.urlopen(req, timeout=timeout_s) as resp:
            reply = json.loads(resp.read() or b"{}")
    except urllib.error.HTTPError as exc:
        detail = exc.read()[:2000].decode("utf-8", "replace")
        try:
            issue = json.loads(detail)["issue"][0]
            detail = issue.get("diagnostics") or issue.get("details", {}).get("text") or detail
        except (ValueError, KeyError, IndexError, TypeError):
            pass
        raise KinetrackError(f"FHIR server refused the bundle: HTTP {exc.code}: {detail[:300]}") from None
    except (urllib.error.URLError, OSError) as exc:
        raise KinetrackError(f"FHIR server {base_url} unreachable: {exc}") from None
    if reply.get("resourceType") != "Bundle" or reply.get("type") != "transaction-response":
        raise KinetrackError("FHIR server did not answer with a transaction-response Bundle")
    return reply
