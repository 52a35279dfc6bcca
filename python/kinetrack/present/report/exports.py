"""The report's exports beside the tables (CSV + Parquet, `analyse.summary.write_tables`): the
daily figures as a FHIR R4 transaction Bundle (`export.fhir`, the hospital-integration
export) and the signals as EDF+ (`export.edf`). Each export that cannot be made (no start
time for FHIR, no samples for EDF) is named with its reason, not skipped silently."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .localtime import Clock

FHIR_FILE = "fhir_bundle.json"
EDF_FILE = "signals.edf"


def write_exports(
    out_dir,
    days: list[dict],
    bouts: list[dict],
    alerts: list[dict],
    events: list[dict],
    clock: Clock,
    samples: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    patient: str = "patient",
    device: str = "sensor",
) -> tuple[list[str], dict[str, str]]:
    """(files written, {export: why not}) in `out_dir`."""
    out = Path(out_dir)
    files, missing = [], {}
    if clock.known:
        from ...export import fhir

        inp = fhir.ExportInput(
            patient=patient,
            start=clock.start_utc,
            tz=clock.tz,
            days=days,
            bouts=bouts,
            alerts=alerts,
            sensor=fhir.DeviceInfo(id=device, name=device, kind="sensor"),
        )
        (out / FHIR_FILE).write_text(json.dumps(fhir.build_bundle(inp), indent=1))
        files.append(FHIR_FILE)
    else:
        missing["fhir"] = "the recording's start time is unknown (FHIR needs dates)"
    if samples is not None:
        from ...export.edf import write_edf

        t, acc, gyr = samples
        write_edf(out / EDF_FILE, t, acc, gyr, clock.start_utc, patient=patient, annotations=[*events, *alerts])
        files.append(EDF_FILE)
    else:
        missing["edf"] = "the samples were not given"
    return files, missing
