"""The FHIR export phase of `kinetrack bench serve_scale`: wall time and bytes of the bundles for
`--fhir-patient-days` synthetic patient-days."""

from __future__ import annotations

import json
import time

import numpy as np

from .serve_scale_load import record


def fhir_export(patient_days: int, bouts_per_day: int) -> list[dict]:
    from datetime import datetime, timezone

    from ..analyse.summary import DICTIONARY
    from ..export import fhir

    rng = np.random.default_rng(0)
    days_per_patient = 10
    n_pat = max(1, patient_days // days_per_patient)
    t0, cpu0 = time.perf_counter(), time.process_time()
    total_bytes = 0
    entries = 0
    for p in range(n_pat):
        days = [
            {k: (d if k == "day" else float(rng.uniform(0, 100))) for k in DICTIONARY} for d in range(days_per_patient)
        ]
        bouts = []
        for d in range(days_per_patient):
            starts = np.sort(rng.uniform(0, 86000, bouts_per_day)) + d * 86400.0
            bouts += [{"start_s": float(s), "end_s": float(s) + 40.0, "n_steps": 70} for s in starts]
        alerts = [
            {"rule": "inactivity", "time_s": d * 86400.0 + 50000.0, "severity": "warning", "message": "inactive"}
            for d in range(days_per_patient)
        ]
        inp = fhir.ExportInput(
            patient=f"p{p:05d}",
            start=datetime(2026, 3, 1, tzinfo=timezone.utc),
            days=days,
            bouts=bouts,
            alerts=alerts,
            sensor=fhir.DeviceInfo(f"imu-{p}", "trunk IMU", "sensor"),
            gateway=fhir.DeviceInfo(f"gw-{p}", "gateway", "gateway"),
        )
        b = fhir.build_bundle(inp)
        entries += len(b["entry"])
        total_bytes += len(json.dumps(b, separators=(",", ":")).encode())
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    pd = n_pat * days_per_patient
    return [
        record(
            "fhir_export_s",
            round(wall, 3),
            "s",
            cpu_s=round(cpu, 3),
            patient_days=pd,
            bouts_per_day=bouts_per_day,
            entries=entries,
        ),
        record("fhir_export_bytes", total_bytes, "bytes", patient_days=pd, per_patient_day=round(total_bytes / pd)),
    ]
