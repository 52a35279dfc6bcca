"""EDF+ export of a recording's signals (pyedflib), for labs whose tools read EDF: the three
specific forces (m/s²) and three angular rates (rad/s) on a uniform grid at the recording's
median rate rounded to whole hertz (EDF needs a fixed number of samples per data record),
linearly interpolated from the device's samples. A gap longer than `GAP_S` is not bridged:
its samples are 0 and an EDF+ annotation `no data` covers it. Events and alerts become
annotations at their device time.

EDF header fields are 7-bit ASCII of fixed length: names and notes are transliterated to ASCII
(other characters become '?') and cut to the field, which the reader sees as given."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

import numpy as np

from ..errors import KinetrackError

GAP_S = 1.0
CHANNELS = (
    ("acc_x", "m/s2", 0),
    ("acc_y", "m/s2", 1),
    ("acc_z", "m/s2", 2),
    ("gyr_x", "rad/s", 0),
    ("gyr_y", "rad/s", 1),
    ("gyr_z", "rad/s", 2),
)
DIGITAL = (-32768, 32767)


def _ascii(text: str, n: int) -> str:
    """EDF+ header subfield: ASCII, spaces as '_' (the subfield separator is a space)."""
    return str(text).encode("ascii", "replace").decode("ascii").replace("\n", " ").replace(" ", "_")[:n]


def _edf_limit(v: float, up: bool) -> float:
    """`v` rounded outward to a number EDF's 8-character field holds exactly."""
    for dec in range(6, -1, -1):
        f = 10.0**dec
        r = (np.ceil(v * f) if up else np.floor(v * f)) / f
        if len(f"{r:.{dec}f}".rstrip("0").rstrip(".")) <= 8:
            return float(r)
    raise KinetrackError(f"signal value {v} does not fit an EDF header field")


def uniform_signals(time_s, acc_m_s2, gyr_rad_s, gap_s: float = GAP_S):
    """(grid_s, signals (6, M), rate_hz, gaps [(start_s, duration_s)]) on the uniform grid."""
    t = np.asarray(time_s, float)
    if t.ndim != 1 or len(t) < 2:
        raise KinetrackError("EDF export needs at least two samples")
    if not np.all(np.diff(t) > 0):
        raise KinetrackError("EDF export needs strictly increasing sample times")
    dt = np.diff(t)
    rate_hz = float(max(1, round(1.0 / float(np.median(dt)))))
    grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * rate_hz)) + 1) / rate_hz
    sig = np.empty((6, len(grid)))
    for k, (name, _, col) in enumerate(CHANNELS):
        src = acc_m_s2 if name.startswith("acc") else gyr_rad_s
        sig[k] = np.interp(grid, t, np.asarray(src, float)[:, col])
    gaps = []
    for i in np.flatnonzero(dt > gap_s):
        a, b = t[i], t[i + 1]
        sig[:, (grid > a) & (grid < b)] = 0.0
        gaps.append((float(a - t[0]), float(b - a)))
    return grid, sig, rate_hz, gaps


def write_edf(
    path,
    time_s,
    acc_m_s2,
    gyr_rad_s,
    start_utc: datetime | None = None,
    patient: str = "",
    annotations: list[dict] = (),
    equipment: str = "kinetrack",
) -> Path:
    """Write an EDF+ file; `annotations`: dicts with time_s (device seconds), optional
    duration_s and a text (`text`, `kind` or `rule`). Returns the path."""
    import pyedflib

    path = Path(path)
    grid, sig, rate_hz, gaps = uniform_signals(time_s, acc_m_s2, gyr_rad_s)
    t0 = float(np.asarray(time_s, float)[0])
    headers = []
    for k, (name, unit, _) in enumerate(CHANNELS):
        lo, hi = float(np.min(sig[k])), float(np.max(sig[k]))
        if hi - lo < 1e-6:
            lo, hi = lo - 1.0, hi + 1.0
        lo, hi = _edf_limit(lo, up=False), _edf_limit(hi, up=True)
        headers.append(
            {
                "label": name,
                "dimension": unit,
                "sample_frequency": rate_hz,
                "physical_min": lo,
                "physical_max": hi,
                "digital_min": DIGITAL[0],
                "digital_max": DIGITAL[1],
                "transducer": "IMU accelerometer" if name.startswith("acc") else "IMU gyroscope",
                "prefilter": "",
            }
        )
    w = pyedflib.EdfWriter(str(path), len(CHANNELS), file_type=pyedflib.FILETYPE_EDFPLUS)
    try:
        w.setSignalHeaders(headers)
        if start_utc is not None:
            from datetime import timedelta, timezone

            w.setStartdatetime((start_utc + timedelta(seconds=t0)).astimezone(timezone.utc).replace(tzinfo=None))
        w.setPatientName(_ascii(patient or "X", 40))
        w.setEquipment(_ascii(equipment, 40))
        # Whole data records only: pad the end to a full second with the last value.
        n = sig.shape[1]
        pad = (-n) % int(rate_hz)
        if pad:
            sig = np.concatenate([sig, np.repeat(sig[:, -1:], pad, axis=1)], axis=1)
        w.writeSamples([np.ascontiguousarray(s) for s in sig])
        for a, d in gaps:
            w.writeAnnotation(a, d, "no data")
        for ann in annotations:
            ts = float(ann.get("time_s", np.nan))
            if np.isfinite(ts):
                text = ann.get("text") or ann.get("kind") or ann.get("rule") or "event"
                w.writeAnnotation(ts - t0, float(ann.get("duration_s", -1) or -1), _ascii(text, 40))
    finally:
        w.close()
    return path
