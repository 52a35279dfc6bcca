"""The service's read-only FHIR facade (serve/fhir_api.py) on the real app and storage (SQLite in a
temp dir): searchset Bundles that validate against the R4 models of `fhir.resources`, days cut at
the patient's local midnight, references resolvable within the Bundle, access as for the rest of
the API (401 without a token, 404 for another clinician's patient), every read audited."""

from __future__ import annotations

import time
from datetime import datetime
from zoneinfo import ZoneInfo

import pytest

r4 = pytest.importorskip("fhir.resources.R4B", reason="fhir.resources (PyPI) not installed")
from fastapi.testclient import TestClient

from kinetrack.serve.app import PREFIX, create_app
from kinetrack.serve.auth import hash_password
from kinetrack.serve.config import ServeConfig
from kinetrack.serve.fhir_api import router
from kinetrack.serve.storage.base import canonical_json

PW = "clinician-password-1"
BERLIN = ZoneInfo("Europe/Berlin")
FALL_UTC = datetime(2026, 3, 2, 9, 15, 30, tzinfo=BERLIN).timestamp()


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    app = create_app(ServeConfig(tmp_path_factory.mktemp("fhir-api") / "data"))
    if not any(getattr(r, "path", "").startswith(f"{PREFIX}/fhir") for r in app.routes):
        app.include_router(router, prefix=PREFIX)
    st = app.state.svc.storage
    for u in ("dr_a", "dr_b"):
        st.create_user(u, hash_password(PW), "clinician", u)
    st.create_patient("p1", "Ann", "Europe/Berlin", "lower_back", "thesis-nelson2005")
    st.create_patient("p2", "Bob", "UTC", "lower_back", "thesis-nelson2005")
    st.assign("p1", "dr_a")
    st.assign("p2", "dr_b")
    st.create_device("d1", "p1", "trunk", None)
    now = time.time()
    st.store_outputs(
        epochs=[],
        events=[
            {"patient_id": "p1", "device_id": "d1", "kind": "bout", "time_utc": FALL_UTC - 600.0, "time_s": 400.0,
             "data": canonical_json({"start_s": 400.0, "end_s": 460.0, "n_steps": 97})},
        ],
        days=[
            {"patient_id": "p1", "day": "2026-03-02", "updated_at": now,
             "data": canonical_json({"steps": 5120, "lying_h": 7.5, "standing_h": 2.0, "upright_moving_h": 1.5,
                                     "sitting_h": 6.0, "ws_all_avg": 1.02, "sit_to_stand": 14})},
        ],
        completeness=[],
        alerts=[
            {"patient_id": "p1", "device_id": "d1", "rule": "fall", "severity": "urgent", "message": "possible fall",
             "event_time": FALL_UTC, "time_s": 1000.0, "raised_at": now, "late": False, "state": "new", "data": "{}"},
        ],
        checkpoint=None,
    )  # fmt: skip
    with TestClient(app) as c:
        tok = c.post(f"{PREFIX}/auth/login", json={"username": "dr_a", "password": PW}).json()["token"]
        c.headers["Authorization"] = f"Bearer {tok}"
        yield c, st


def validate(bundle: dict) -> None:
    r4.get_fhir_model_class("Bundle").model_validate(bundle)
    for e in bundle["entry"]:
        r4.get_fhir_model_class(e["resource"]["resourceType"]).model_validate(e["resource"])


def test_observations_of_a_patient(client):
    c, st = client
    r = c.get(f"{PREFIX}/fhir/Observation", params={"patient": "p1"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/fhir+json")
    b = r.json()
    validate(b)
    # 6 daily measures (the row has no sleep_h) + 1 bout
    assert b["type"] == "searchset" and b["total"] == len(b["entry"]) == 7
    obs = {e["resource"]["code"]["coding"][0]["code"]: e["resource"] for e in b["entry"]}
    steps = obs["41950-7"]
    assert steps["valueQuantity"]["value"] == 5120
    assert steps["subject"] == {"reference": "Patient/p1"}
    # 2 March in Berlin is 00:00+01:00 to 00:00+01:00 the next day.
    assert steps["effectivePeriod"] == {
        "start": "2026-03-02T00:00:00.000+01:00",
        "end": "2026-03-03T00:00:00.000+01:00",
    }
    assert obs["time-upright"]["valueQuantity"]["value"] == 3.5
    bout = obs["55423-8"]
    assert bout["valueQuantity"]["value"] == 97
    b0 = datetime.fromisoformat(bout["effectivePeriod"]["start"]).timestamp()
    assert b0 == pytest.approx(FALL_UTC - 600.0)
    assert all(e["fullUrl"].endswith(f"/fhir/Observation/{e['resource']['id']}") for e in b["entry"])
    assert any(a["action"] == "fhir.search" and a["patient_id"] == "p1" for a in st.list_audit(limit=1000).items)


def test_everything_resolves_references_and_carries_the_fall(client):
    c, _ = client
    b = c.get(f"{PREFIX}/fhir/Patient/p1/$everything").json()
    validate(b)
    by_type: dict[str, list] = {}
    for e in b["entry"]:
        by_type.setdefault(e["resource"]["resourceType"], []).append(e["resource"])
    assert {k: len(v) for k, v in by_type.items()} == {"Device": 1, "Observation": 7, "DetectedIssue": 1, "Flag": 1}
    device_ref = f"Device/{by_type['Device'][0]['id']}"
    assert all(o["device"]["reference"] == device_ref for o in by_type["Observation"])
    issue = by_type["DetectedIssue"][0]
    assert datetime.fromisoformat(issue["identifiedDateTime"]).timestamp() == pytest.approx(FALL_UTC)
    assert issue["author"]["reference"] == device_ref and issue["severity"] == "high"
    # Two reads give the same ids (stable identifiers).
    again = c.get(f"{PREFIX}/fhir/Patient/p1/$everything").json()
    assert [e["fullUrl"] for e in again["entry"]] == [e["fullUrl"] for e in b["entry"]]


def test_access_rules(client):
    c, _ = client
    assert c.get(f"{PREFIX}/fhir/Observation", params={"patient": "p2"}).status_code == 404
    assert c.get(f"{PREFIX}/fhir/Observation", params={"patient": "nobody"}).status_code == 404
    r = c.get(f"{PREFIX}/fhir/Medication", params={"patient": "p1"})
    assert r.status_code == 404 and r.json()["resourceType"] == "OperationOutcome"
    meta = c.get(f"{PREFIX}/fhir/metadata").json()
    r4.get_fhir_model_class("CapabilityStatement").model_validate(meta)
    assert meta["fhirVersion"] == "4.0.1"
    c.cookies.clear()  # the login's session cookie
    del c.headers["Authorization"]
    assert c.get(f"{PREFIX}/fhir/Observation", params={"patient": "p1"}).status_code == 401
    assert c.get(f"{PREFIX}/fhir/Patient/p1/$everything").status_code == 401
