"""An API fuzz run from the OpenAPI document (schemathesis): every operation, a bounded number
of generated requests each, as the admin (who may reach every endpoint) — no answer is a 5xx,
and every error is a problem document."""

from __future__ import annotations

import pytest

from serve_harness import ADMIN_PW, Server, auth, login, setup_data

schemathesis = pytest.importorskip("schemathesis", reason="schemathesis is not installed (dev extra)")
from hypothesis import HealthCheck, given, settings  # noqa: E402

pytestmark = pytest.mark.slow
EXAMPLES = 6


def test_openapi_fuzz_no_server_errors(tmp_path):
    data = tmp_path / "data"
    setup_data(data)
    srv = Server(data).start()
    try:
        headers = auth(login(srv.url, "admin", ADMIN_PW))
        schema = schemathesis.openapi.from_url(f"{srv.url}/api/v1/openapi.json")
        failures, n_ops = [], 0
        for result in schema.get_all_operations():
            op = result.ok()
            if op.path == "/api/v1/auth/logout":
                continue  # would end the fuzzing session's own sign-in
            n_ops += 1

            @settings(max_examples=EXAMPLES, deadline=None, database=None, suppress_health_check=list(HealthCheck))
            @given(case=op.as_strategy())
            def run(case):
                r = case.call(base_url=srv.url, headers={**(case.headers or {}), **headers}, timeout=30)
                if r.status_code >= 500:
                    failures.append((case.method, case.formatted_path, r.status_code, r.text[:300]))
                elif r.status_code >= 400:
                    ct = {k.lower(): v for k, v in r.headers.items()}.get("content-type", "")
                    ct = ct[0] if isinstance(ct, list) else ct
                    # FHIR endpoints answer errors as FHIR OperationOutcome (application/fhir+json).
                    want = ("application/problem+json", "application/fhir+json")
                    if not ct.startswith(want if op.path.startswith("/api/v1/fhir") else want[:1]):
                        failures.append(
                            (case.method, case.formatted_path, r.status_code, f"not a problem document: {ct}")
                        )

            run()
        assert n_ops > 30
        assert not failures, failures[:5]
    finally:
        srv.stop()
