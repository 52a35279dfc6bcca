"""Lab Streaming Layer outlets for a live device: one stream of the raw sample words and one of
the calibrated SI channels, each with the standard channel metadata (XDF `desc/channels/channel`:
label, unit, type), the device profile's nominal rate, and the recording's clock mapped to LSL
time, so a lab records kinetrack beside its other instruments (LabRecorder → XDF).

Clock: a sample's LSL timestamp is its device time `time_s` plus one offset fixed at the first
sample (`lsl_minus_device_s` = LSL `local_clock()` − device time on arrival). The device's own
sample spacing is kept (no host-arrival jitter); `clock_offset` reports the offset so the
recording's events can carry it. Device-clock drift against the host is left to LSL's own
clock synchronisation of the inlet side.

`pylsl` (PyPI; its wheel bundles liblsl) is imported only when an outlet is made."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import KinetrackError

AXES = ("x", "y", "z")
STREAM_TYPE = "IMU"
# Calibrated channels: (table column, label, unit, XDF-style channel type).
CALIBRATED: tuple[tuple[str, str, str, str], ...] = (
    *((f"acc_{a}_m_s2", f"acc_{a}", "m/s^2", "Acceleration") for a in AXES),
    *((f"gyr_{a}_rad_s", f"gyr_{a}", "rad/s", "AngularVelocity") for a in AXES),
    *((f"temp_{a}_c", f"temp_{a}", "degC", "Temperature") for a in AXES),
)


def _pylsl():
    try:
        import pylsl
    except (ImportError, RuntimeError, OSError) as exc:  # RuntimeError: liblsl not found
        raise KinetrackError(f"Lab Streaming Layer unavailable: {exc} (pip install pylsl)") from None
    return pylsl


def _describe(info, channels: list[tuple[str, str, str]], profile, part: str) -> None:
    desc = info.desc()
    chans = desc.append_child("channels")
    for label, unit, ctype in channels:
        c = chans.append_child("channel")
        c.append_child_value("label", label)
        c.append_child_value("unit", unit)
        c.append_child_value("type", ctype)
    acq = desc.append_child("acquisition")
    acq.append_child_value("manufacturer", "kinetrack")
    acq.append_child_value("model", str(profile.name))
    acq.append_child_value("wire_format", str(profile.wire_format))
    acq.append_child_value("part", part)


@dataclass
class LslOutlets:
    """The raw and calibrated outlets of one device; `push(table)` per decoded chunk."""

    profile: Any
    name: str = "kinetrack"
    source_id: str = "kinetrack"
    raw: Any = None
    calibrated: Any = None
    lsl_minus_device_s: float | None = None
    sent: int = 0
    _raw_cols: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        from ..io.recording_wire import wire_format

        lsl = _pylsl()
        wf = wire_format(self.profile.wire_format)
        rate = float(self.profile.to_dict().get("nominal_rate_hz") or 0.0)  # 0: irregular
        self._raw_cols = [f"raw_{i}" for i in range(wf.words)]
        raw_info = lsl.StreamInfo(
            f"{self.name}-raw", STREAM_TYPE, wf.words, rate, lsl.cf_int32, f"{self.source_id}-raw"
        )
        _describe(raw_info, [(c, "counts", "Raw") for c in self._raw_cols], self.profile, "raw")
        cal_info = lsl.StreamInfo(
            f"{self.name}-calibrated", STREAM_TYPE, len(CALIBRATED), rate, lsl.cf_double64, f"{self.source_id}-cal"
        )
        _describe(cal_info, [c[1:] for c in CALIBRATED], self.profile, "calibrated")
        self.raw = lsl.StreamOutlet(raw_info)
        self.calibrated = lsl.StreamOutlet(cal_info)
        self._clock = lsl.local_clock

    def wait_for_inlets(self, timeout_s: float) -> bool:
        """Until both outlets have a consumer, or `timeout_s` passes; True when they have."""
        t_end = self._clock() + timeout_s
        ok = self.raw.wait_for_consumers(timeout_s)
        return bool(ok and self.calibrated.wait_for_consumers(max(0.0, t_end - self._clock())))

    def clock_offset(self) -> float | None:
        return self.lsl_minus_device_s

    def push(self, table) -> int:
        """Push one decoded chunk (a samples table: time_s, raw_i, the SI columns); returns rows."""
        if table is None or table.num_rows == 0:
            return 0
        t = np.asarray(table.column("time_s").to_numpy(), dtype=np.float64)
        if self.lsl_minus_device_s is None:
            self.lsl_minus_device_s = float(self._clock() - t[0])
        stamps = (t + self.lsl_minus_device_s).tolist()
        raw = np.column_stack([np.asarray(table.column(c).to_numpy(), dtype=np.int64) for c in self._raw_cols])
        cal = np.column_stack([np.asarray(table.column(c[0]).to_numpy(), dtype=np.float64) for c in CALIBRATED])
        self.raw.push_chunk(raw.astype(np.int32).tolist(), stamps)
        self.calibrated.push_chunk(cal.tolist(), stamps)
        self.sent += len(t)
        return len(t)

    def close(self) -> None:
        self.raw = self.calibrated = None


def recorder_hook(profile, name: str, subject: str | None = None, wait_for_inlet_s: float = 0.0):
    """An `on_chunk(table, writer)` for `source.recorder.record`: pushes every decoded chunk to
    the outlets and logs the clock mapping once as a recording event (`lsl_clock`). With
    `wait_for_inlet_s` it first waits that long for an inlet on each outlet (an inlet only
    receives samples pushed after it connected)."""
    outlets = LslOutlets(profile, name=name, source_id=f"{name}-{subject}" if subject else name)
    if wait_for_inlet_s > 0:
        outlets.wait_for_inlets(wait_for_inlet_s)

    def on_chunk(table, writer) -> None:
        first = outlets.lsl_minus_device_s is None
        outlets.push(table)
        if first and outlets.lsl_minus_device_s is not None:
            writer.event(
                "lsl_clock",
                lsl_minus_device_s=outlets.lsl_minus_device_s,
                streams=[f"{name}-raw", f"{name}-calibrated"],
            )

    on_chunk.outlets = outlets  # type: ignore[attr-defined]
    return on_chunk
