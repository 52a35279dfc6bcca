"""FHIR daily Observations sit on the patient's local calendar days: local midnight to local
midnight, 23 h on the spring daylight-saving change and 25 h in autumn (Europe/Berlin 2026:
29 March and 25 October)."""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

from kinetrack.export import fhir


def _periods(start_utc: datetime, n_days: int, tz: str | None) -> list[tuple[datetime, datetime]]:
    inp = fhir.ExportInput(
        patient="p1",
        start=start_utc,
        tz=tz,
        days=[{"day": d, "steps": 1000.0 + d} for d in range(n_days)],
        bouts=[],
        alerts=[],
        sensor=fhir.DeviceInfo(id="s1", name="s1", kind="sensor"),
    )
    out = []
    for r in fhir.resources(fhir.build_bundle(inp)):
        if r["resourceType"] == "Observation" and r["code"]["coding"][0]["code"] == "41950-7":
            p = r["effectivePeriod"]
            out.append((datetime.fromisoformat(p["start"]), datetime.fromisoformat(p["end"])))
    return sorted(out)


def test_days_follow_local_midnights_across_both_changes():
    # 27 March 2026 09:30 in Berlin (CET, UTC+1).
    spring = _periods(datetime(2026, 3, 27, 8, 30, tzinfo=timezone.utc), 4, "Europe/Berlin")
    hours = [(b - a).total_seconds() / 3600 for a, b in spring]
    assert hours == [24.0, 24.0, 23.0, 24.0]
    assert spring[0][0].isoformat() == "2026-03-27T00:00:00+01:00"
    assert spring[3][0].isoformat() == "2026-03-30T00:00:00+02:00"
    autumn = _periods(datetime(2026, 10, 24, 20, 0, tzinfo=timezone.utc), 2, "Europe/Berlin")
    assert [(b - a).total_seconds() / 3600 for a, b in autumn] == [24.0, 25.0]
    # Days run on without gaps or overlaps.
    assert all(spring[i][1] == spring[i + 1][0] for i in range(len(spring) - 1))


def test_a_start_late_in_the_local_evening_is_on_that_local_date():
    # 23:50 local on 1 June (UTC+2) is 21:50 UTC: day 0 is 1 June local, not 1 June UTC midnight.
    (a, b), *_ = _periods(datetime(2026, 6, 1, 21, 50, tzinfo=timezone.utc), 1, "Europe/Berlin")
    assert a.isoformat() == "2026-06-01T00:00:00+02:00" and b - a == timedelta(hours=24)
