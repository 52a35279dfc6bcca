"""FHIR R4 export: every resource validates against the R4 models of `fhir.resources`
(`fhir.resources.R4B`: R4B changed no resource used here from R4), values equal the report's
tables, the export is deterministic, and posting it twice to a FHIR server (a small peer that
applies conditional creates as the spec says) creates nothing the second time."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import threading
from datetime import datetime, timedelta, timezone
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from kinetrack.errors import KinetrackError
from kinetrack.export import fhir

r4 = pytest.importorskip("fhir.resources.R4B", reason="fhir.resources (PyPI) not installed")

TZ = timezone(timedelta(hours=1))
START = datetime(2026, 3, 1, 8, 30, tzinfo=TZ)


class FhirPeer:
    """A tiny FHIR server on 127.0.0.1 (a test peer): transactions with conditional creates
    (`ifNoneExist: identifier=system|value` → 200 and the existing resource, else 201); it keeps
    what it created and records every request."""

    def __init__(self, fail_with: int | None = None) -> None:
        self.requests: list[dict] = []
        self.store: dict[str, dict] = {}
        peer = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args) -> None:
                pass

            def do_POST(self) -> None:
                body = self.rfile.read(int(self.headers.get("Content-Length", 0)))
                peer.requests.append({"path": self.path, "headers": dict(self.headers), "body": body})
                if fail_with:
                    issue = {"severity": "error", "code": "invalid", "diagnostics": "peer refuses by request"}
                    self._send(fail_with, {"resourceType": "OperationOutcome", "issue": [issue]})
                else:
                    self._send(200, peer.transaction(json.loads(body)))

            def _send(self, code: int, doc: dict) -> None:
                out = json.dumps(doc).encode()
                self.send_response(code)
                self.send_header("Content-Type", "application/fhir+json")
                self.send_header("Content-Length", str(len(out)))
                self.end_headers()
                self.wfile.write(out)

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/fhir"

    def _find(self, rtype: str, cond: str) -> str | None:
        key, _, val = cond.partition("=")
        assert key == "identifier", cond
        system, _, value = val.partition("|")
        for loc, res in self.store.items():
            ids = res.get("identifier", [])
            if loc.startswith(rtype + "/") and any(i["system"] == system and i["value"] == value for i in ids):
                return loc
        return None

    def transaction(self, bundle: dict) -> dict:
        assert bundle["resourceType"] == "Bundle" and bundle["type"] == "transaction"
        out = []
        for e in bundle["entry"]:
            req, res = e["request"], e["resource"]
            assert req["method"] == "POST" and req["url"] == res["resourceType"]
            existing = self._find(res["resourceType"], req["ifNoneExist"])
            if existing:
                out.append({"response": {"status": "200 OK", "location": existing}})
            else:
                loc = f"{res['resourceType']}/{len(self.store) + 1}"
                self.store[loc] = res
                out.append({"response": {"status": "201 Created", "location": loc}})
        return {"resourceType": "Bundle", "type": "transaction-response", "entry": out}

    def __enter__(self) -> FhirPeer:
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()
        return self

    def __exit__(self, *exc) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


def days_rows() -> list[dict]:
    return [
        {"day": 0, "steps": 4210, "standing_h": 2.5, "upright_moving_h": 1.25, "lying_h": 8.0, "sitting_h": 6.0,
         "ws_all_avg": 0.93, "sit_to_stand": 17, "sleep_h": 7.4},
        {"day": 1, "steps": 3100, "standing_h": 2.0, "upright_moving_h": 1.0, "lying_h": 9.0, "sitting_h": 7.0,
         "ws_all_avg": float("nan"), "sit_to_stand": 11, "sleep_h": 6.9},
    ]  # fmt: skip


BOUTS = [{"start_s": 3600.0, "end_s": 3660.5, "n_steps": 88}, {"start_s": 90000.0, "end_s": 90030.0, "n_steps": 41}]
ALERTS = [
    {"rule": "fall", "time_s": 100000.25, "severity": "urgent", "message": "possible fall", "data": {}},
    {"rule": "inactivity", "time_s": 50000.0, "severity": "warning", "message": "inactive", "data": {}},
]


def export_input(**kw) -> fhir.ExportInput:
    base = dict(
        patient="p-001",
        start=START,
        days=days_rows(),
        bouts=BOUTS,
        alerts=ALERTS,
        sensor=fhir.DeviceInfo("imu-42", "trunk IMU", "sensor", model="imu28", version="1.2"),
        gateway=fhir.DeviceInfo("gw-7", "home gateway", "gateway"),
    )
    base.update(kw)
    return fhir.ExportInput(**base)


def normalised(x):
    """Date-times as instants (the models re-serialise 00:00:00.000 as 00:00:00)."""
    if isinstance(x, dict):
        return {k: normalised(v) for k, v in x.items()}
    if isinstance(x, list):
        return [normalised(v) for v in x]
    if isinstance(x, str) and len(x) >= 20 and x[4] == "-" and "T" in x:
        return datetime.fromisoformat(x)
    return x


def by_code(bundle: dict, code: str) -> list[dict]:
    return [r for r in fhir.resources(bundle) if r.get("code", {}).get("coding", [{}])[0].get("code") == code]


def test_every_resource_validates_against_r4_models():
    bundle = fhir.build_bundle(export_input())
    r4.get_fhir_model_class("Bundle").model_validate(bundle)
    kinds = {}
    for res in fhir.resources(bundle):
        model = r4.get_fhir_model_class(res["resourceType"]).model_validate(res)
        # The model's own serialisation carries every field we wrote (nothing dropped as unknown).
        assert normalised(json.loads(model.model_dump_json(exclude_none=True))) == normalised(res)
        kinds[res["resourceType"]] = kinds.get(res["resourceType"], 0) + 1
    # 2 days x 7 measures, 2 bouts; 2 devices; 2 alerts as DetectedIssue, the fall also as Flag.
    assert kinds == {"Device": 2, "Observation": 16, "DetectedIssue": 2, "Flag": 1}


def test_values_codes_and_periods_follow_the_tables():
    bundle = fhir.build_bundle(export_input())
    steps = by_code(bundle, "41950-7")
    assert [o["valueQuantity"]["value"] for o in steps] == [4210, 3100]
    assert steps[0]["code"]["coding"][0]["system"] == "http://loinc.org"
    assert steps[0]["valueQuantity"]["code"] == "{steps}"
    # Day 0 is the start's local calendar day (00:00 to 24:00 at +01:00).
    assert steps[0]["effectivePeriod"] == {
        "start": "2026-03-01T00:00:00.000+01:00",
        "end": "2026-03-02T00:00:00.000+01:00",
    }
    upright = by_code(bundle, "time-upright")
    assert [o["valueQuantity"]["value"] for o in upright] == [3.75, 3.0]
    assert upright[0]["code"]["coding"][0]["system"] == fhir.KINETRACK_CODE_SYSTEM
    assert [o["valueQuantity"]["value"] for o in by_code(bundle, "93832-4")] == [7.4, 6.9]
    assert [o["valueQuantity"]["value"] for o in by_code(bundle, "sit-to-stand-count")] == [17, 11]
    speed = by_code(bundle, "walking-speed")
    assert speed[0]["valueQuantity"] == {
        "value": 0.93,
        "system": "http://unitsofmeasure.org",
        "code": "m/s",
        "unit": "m/s",
    }
    # A NaN day value is absent with a reason, never a number.
    assert "valueQuantity" not in speed[1] and speed[1]["dataAbsentReason"]["coding"][0]["code"] == "unknown"
    bouts = by_code(bundle, "55423-8")
    assert [o["valueQuantity"]["value"] for o in bouts] == [88, 41]
    t0 = datetime.fromisoformat(bouts[0]["effectivePeriod"]["start"])
    t1 = datetime.fromisoformat(bouts[0]["effectivePeriod"]["end"])
    assert t0 - START == timedelta(seconds=3600) and (t1 - t0).total_seconds() == pytest.approx(60.5)
    # Observations point at the sensor Device, whose parent is the gateway, by fullUrl.
    urls = {e["resource"]["identifier"][0]["value"]: e["fullUrl"] for e in bundle["entry"]}
    sensor = next(
        r for r in fhir.resources(bundle) if r["resourceType"] == "Device" and r.get("modelNumber") == "imu28"
    )
    assert sensor["parent"]["reference"] == urls["device/gw-7"]
    assert all(o["device"]["reference"] == urls["device/imu-42"] for o in steps + bouts)
    assert steps[0]["subject"]["reference"] == "Patient?identifier=urn:kinetrack:patient|p-001"


def test_day_offset_cuts_days_as_the_report_did():
    bundle = fhir.build_bundle(export_input(day_offset_s=0.0))
    steps = by_code(bundle, "41950-7")
    assert steps[1]["effectivePeriod"]["start"] == "2026-03-02T08:30:00.000+01:00"


def test_fall_alert_is_flag_and_detected_issue_with_the_event_time():
    bundle = fhir.build_bundle(export_input())
    issues = [r for r in fhir.resources(bundle) if r["resourceType"] == "DetectedIssue"]
    flags = [r for r in fhir.resources(bundle) if r["resourceType"] == "Flag"]
    fall = next(i for i in issues if i["code"]["coding"][0]["code"] == "alert-fall")
    when = START + timedelta(seconds=100000.25)
    assert datetime.fromisoformat(fall["identifiedDateTime"]) == when
    assert fall["severity"] == "high"
    assert len(flags) == 1 and datetime.fromisoformat(flags[0]["period"]["start"]) == when
    assert flags[0]["category"][0]["coding"][0]["code"] == "safety"
    # Idempotency key of an alert: patient, rule, event time.
    assert fall["identifier"][0]["value"] == f"p-001/alert/fall/{when.isoformat(timespec='milliseconds')}"


def test_export_is_deterministic_and_identifiers_unique():
    a = json.dumps(fhir.build_bundle(export_input()))
    b = json.dumps(fhir.build_bundle(export_input()))
    assert a == b
    bundle = json.loads(a)
    idents = [e["resource"]["identifier"][0]["value"] for e in bundle["entry"]]
    assert len(set(idents)) == len(idents)
    for e in bundle["entry"]:
        ident = e["resource"]["identifier"][0]
        assert e["request"] == {
            "method": "POST",
            "url": e["resource"]["resourceType"],
            "ifNoneExist": f"identifier={ident['system']}|{ident['value']}",
        }
    assert len({e["fullUrl"] for e in bundle["entry"]}) == len(idents)


def test_post_twice_creates_no_duplicates():
    bundle = fhir.build_bundle(export_input())
    with FhirPeer() as peer:
        first = fhir.post_bundle(peer.url, bundle)
        n = len(peer.store)
        second = fhir.post_bundle(peer.url, fhir.build_bundle(export_input()))
    assert n == len(bundle["entry"])
    assert all(e["response"]["status"].startswith("201") for e in first["entry"])
    assert all(e["response"]["status"].startswith("200") for e in second["entry"])
    assert len(peer.store) == n
    assert peer.requests[0]["path"] == "/fhir"
    assert peer.requests[0]["headers"]["Content-Type"] == "application/fhir+json"
    # A later export with one more day adds only that day's observations.
    more = days_rows() + [dict(days_rows()[0], day=2)]
    with FhirPeer() as peer2:
        fhir.post_bundle(peer2.url, bundle)
        fhir.post_bundle(peer2.url, fhir.build_bundle(export_input(days=more)))
    assert len(peer2.store) == n + len(fhir.DAILY_MEASURES)


def test_server_refusal_names_status_and_issue():
    with FhirPeer(fail_with=422) as peer, pytest.raises(KinetrackError, match="HTTP 422: peer refuses"):
        fhir.post_bundle(peer.url, fhir.build_bundle(export_input()))
    with pytest.raises(KinetrackError, match="http"):
        fhir.post_bundle("ftp://x", {})


def test_bad_input_is_refused_naming_it():
    with pytest.raises(KinetrackError, match="timezone"):
        fhir.build_bundle(export_input(start=START.replace(tzinfo=None)))
    with pytest.raises(KinetrackError, match="walking bout"):
        fhir.build_bundle(export_input(bouts=[{"start_s": 5.0, "end_s": 1.0, "n_steps": 3}]))
    with pytest.raises(KinetrackError, match="no finite time_s"):
        fhir.build_bundle(export_input(alerts=[{"rule": "fall", "time_s": math.nan}]))


def write_report(folder, days) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder.mkdir()
    pq.write_table(pa.Table.from_pylist(days), folder / "daily.parquet")
    pq.write_table(pa.Table.from_pylist(BOUTS), folder / "walking_bouts.parquet")
    rows = [dict(a, data=json.dumps(a["data"])) for a in ALERTS]
    pq.write_table(pa.Table.from_pylist(rows), folder / "alerts.parquet")


@pytest.mark.slow  # three CLI processes, ~3 s
def test_cli_writes_and_posts(tmp_path):
    rep = tmp_path / "rep"
    write_report(rep, days_rows())
    out = tmp_path / "b.json"
    with FhirPeer() as peer:
        cmd = [sys.executable, "-m", "kinetrack", "export", "fhir", str(rep), "--patient", "p-001",
               "--start", START.isoformat(), "--sensor-id", "imu-42", "--gateway-id", "gw-7", "-o", str(out), "--post", peer.url]  # fmt: skip
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        r2 = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert "21 created, 0 already there" in r.stdout and "0 created, 21 already there" in r2.stdout
    bundle = json.loads(out.read_text())
    assert by_code(bundle, "41950-7")[0]["valueQuantity"]["value"] == 4210
    bad = subprocess.run([sys.executable, "-m", "kinetrack", "export", "fhir", str(tmp_path / "nope"), "--patient", "x",
                          "--start", "2026-03-01T00:00:00Z", "-o", str(out)], capture_output=True, text=True, timeout=60)  # fmt: skip
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "not a report folder" in bad.stderr
