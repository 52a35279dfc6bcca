"""The recording session: port → raw.bin (first) → decoder → table, with a live status line.

Survives unplug/replug (the port is retried and the gap logged); stops on `stop`, at the
duration, or on error, and always finalises what it has.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass, field
from typing import TextIO

import numpy as np

from ..io.recording_writer import RecordingWriter
from .serial_port import ReconnectingPort

STATUS_EVENT_S = 10.0


def _vectors(table, prefix: str, suffix: str) -> np.ndarray:
    return np.column_stack([table.column(f"{prefix}_{a}_{suffix}").to_numpy() for a in "xyz"])


def link_health(stats: dict) -> str:
    """The decoder's loss counters in words: a framed IMU link counts damaged frames (CRC) and
    lost ones (sequence counter) exactly; the thesis format only sees resyncs and tick gaps."""
    if "crc_errors" in stats:
        return f"CRC errors {stats.get('crc_errors', 0)}  lost {stats.get('lost_frames', 0)}"
    return f"framing errors {stats.get('framing_errors', 0)}  gaps {stats.get('gaps', 0)}"


@dataclass
class StatusLine:
    """frames/s, the link's loss counters, and the current orientation: the quaternion
    (sensor→earth) and the "down" vector it implies in the sensor frame, from a `Session`
    (estimate stage only, the thesis filter) fed with the rows the recorder decodes."""

    out: TextIO = sys.stderr
    interval_s: float = 1.0
    profile: object = "thesis-nelson2005"
    placement: str | None = None
    _last_t: float = field(default_factory=time.monotonic)
    _last_frames: int = 0
    _session: object = None
    _quat: np.ndarray | None = None
    _down: np.ndarray | None = None
    tty: bool = False

    def __post_init__(self) -> None:
        self.tty = bool(getattr(self.out, "isatty", lambda: False)())
        if not self.tty:
            self.interval_s = max(self.interval_s, 2.0)  # a log, not an animation
        self._session = self._new_session()

    def _new_session(self):
        from ..session import Session, SessionSettings
        from ..session.settings import known_placements

        placement = self.placement if self.placement in known_placements() else None
        # The live view needs the orientation now: no start-up hold, no analysis.
        settings = SessionSettings(
            placement=placement, orientation="thesis", startup=False, analyse=False, with_falls=False, rules=[]
        )
        return Session(self.profile, settings)

    def feed(self, table) -> None:
        """Feed the newly decoded rows to the session (one call per chunk)."""
        if table is None or table.num_rows == 0:
            return
        from .. import _core
        from ..errors import KinetrackError

        t = table["time_s"].to_numpy()
        try:
            last = self._session.qc().get("last_time_s")
            if len(t) and last is not None and t[0] < last:
                self._session = self._new_session()  # the device restarted its clock
            out = self._session.feed_samples(
                t, _vectors(table, "acc", "m_s2"), _vectors(table, "gyr", "rad_s"), drop_unordered=True
            )
            if out.samples is not None and len(out.samples):
                self._quat = np.asarray(out.samples.quat[-1])
                self._down = np.asarray(out.samples.down_sensor[-1])
        except (KinetrackError, _core.CoreError):
            # The live view must never stop a recording.
            self._session = self._new_session()
            self._quat = self._down = None

    def down(self) -> np.ndarray | None:
        """Earth's down seen from the sensor (the thesis's "down" vector), from the session."""
        return self._down

    def maybe_print(self, frames: int, stats: dict, connected: bool, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_t < self.interval_s:
            return
        rate = (frames - self._last_frames) / max(now - self._last_t, 1e-9)
        self._last_t, self._last_frames = now, frames
        d = self.down()
        down = "down —" if d is None else "down [{:+.2f} {:+.2f} {:+.2f}]".format(*d)
        q = "" if self._quat is None else "  q [{:+.3f} {:+.3f} {:+.3f} {:+.3f}]".format(*self._quat)
        state = "" if connected else "  WAITING FOR PORT"
        line = f"{frames} frames  {rate:5.1f} frames/s  {link_health(stats)}  {down}{q}{state}"
        if self.tty:
            self.out.write("\r" + line.ljust(110))
        else:
            self.out.write(line + "\n")
        self.out.flush()


def record(
    port_url: str,
    out,
    profile,
    *,
    placement: str | None = None,
    subject: str | None = None,
    duration_s: float | None = None,
    stop: threading.Event | None = None,
    status_out: TextIO = sys.stderr,
    on_chunk=None,
) -> dict:
    """Record until `stop`, `duration_s` (host seconds) or error; returns the final meta.
    `on_chunk(table, writer)`, when given, sees every newly decoded chunk (e.g. an LSL outlet)."""
    stop = stop or threading.Event()
    pending_events: list = []
    port = ReconnectingPort(port_url, on_event=lambda kind, **f: pending_events.append((kind, f)))
    port.open()  # a missing port fails here, before anything is created
    writer = RecordingWriter(out, profile, port=port_url, placement=placement, subject=subject)
    gaps: list[float] = []

    def on_event(kind: str, **fields) -> None:
        if kind == "disconnect":
            writer.tick(force=True)
        if kind == "reconnect":
            gaps.append(fields["gap_s"])
        writer.event(kind, raw_offset=writer.raw_bytes, **fields)

    for kind, fields in pending_events:
        on_event(kind, **fields)
    port.on_event = on_event
    status = StatusLine(out=status_out, profile=profile, placement=placement)
    t_end = None if duration_s is None else time.monotonic() + duration_s
    last_status_event = time.monotonic()
    try:
        while not stop.is_set() and (t_end is None or time.monotonic() < t_end):
            chunk = port.read()
            if chunk:
                writer.write(chunk)
                status.feed(writer.last_chunk)
                if on_chunk is not None and writer.last_chunk is not None:
                    on_chunk(writer.last_chunk, writer)
                writer.last_chunk = None
            writer.tick()
            status.maybe_print(writer.frames, writer.stats(), port.connected)
            if time.monotonic() - last_status_event >= STATUS_EVENT_S:
                last_status_event = time.monotonic()
                # The decoder's counters carry `frames` too: the writer's count (what reached the
                # table) is the one logged.
                writer.event(
                    "status",
                    **{
                        **writer.stats(),
                        "frames": writer.frames,
                        "raw_bytes": writer.raw_bytes,
                        "connected": port.connected,
                    },
                )
        # Bytes the OS holds at the stop were received before it: store them too.
        chunk = port.drain()
        if chunk:
            writer.write(chunk)
            if on_chunk is not None and writer.last_chunk is not None:
                on_chunk(writer.last_chunk, writer)
            writer.last_chunk = None
    finally:
        port.close()
        still_down = port.down_for_s()
        if still_down is not None:
            gaps.append(round(still_down, 6))
        meta = writer.finalise(disconnects=port.disconnects, disconnected_s=round(float(sum(gaps)), 6))
        if status.tty:
            status_out.write("\n")
    return meta
