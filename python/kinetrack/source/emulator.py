"""The device emulator: the simulator's packets, encoded byte-exact, on a pseudo-terminal.

It behaves like a device's UART at 115200 baud 8N1 (11,520 bytes/s): each packet leaves when the
device produced it (its own irregular timing) or when the line is free, whichever is later;
`speed` runs the clock (and the line) N times faster. The device profile's wire format picks the
encoder (its registry entry in `kinetrack.formats`: the thesis packet, the framed IMU frame, the
WT901's acc + gyr + angle packets). Faults (see `faults.py`) are seeded, act per frame (per
sample) of any format, and are logged in clean-stream byte offsets.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .faults import FaultLog, FaultSpec, corrupt_frame, runs
from .pty_port import PtyPort

BAUD = 115200
BYTES_PER_S = BAUD / 10  # 8N1: start + 8 data + stop bits per byte
FRAME_BYTES = 22  # the thesis packet; `Emission.frame_bytes` is the one in use
_RECENT = 1 << 16  # clean offsets of the last bytes sent, to log what a closed pty loses


@dataclass
class Emission:
    """The packets to send: device clock (`ticks`, as the format's clock: the 16-bit tick, the
    32-bit µs timestamp, a sample index), the counts (M, 9) as the simulator produced them, and
    the true time (s) at which the device starts sending each one (the simulator's
    `send_time_s`). For a format with a sequence counter also the frame sequence numbers and
    the sensor id; for one that sends the device's attitude (wt901) its angle words."""

    ticks: np.ndarray
    data: np.ndarray
    send_s: np.ndarray
    wire_format: str | None = None  # the registry's default format
    seq: np.ndarray | None = None
    sensor_id: int = 0
    angle: np.ndarray | None = None

    @property
    def frame_bytes(self) -> int:
        from ..formats import wire_format

        return wire_format(self.wire_format).frame_bytes

    @property
    def words(self) -> np.ndarray:
        """The sample words on the wire (what a recording's raw_* columns must equal)."""
        from ..formats import wire_format

        return wire_format(self.wire_format).words_from_counts(self.data)

    def encode(self) -> bytes:
        from ..formats import wire_format

        return wire_format(self.wire_format).encode(self)


def simulate_emission(scenario: str, device: str, seed: int, duration_s: float | None):
    """Run the simulator; returns (Emission, DeviceStream), the packets sent in the first
    `duration_s` seconds."""
    from .. import sim
    from ..calibrate import load_profile
    from ..errors import KinetrackError
    from ..formats import FORMATS, wire_format

    if device in FORMATS:  # a wire format's name stands for its default device profile
        device = FORMATS[device].default_profile
    wire_format(load_profile(device).wire_format)  # a format the registry knows (else: one line)
    known = getattr(sim, "SCENARIOS", None)
    if known is not None and scenario not in known:
        raise KinetrackError(f"unknown scenario {scenario!r} (known: {', '.join(sorted(known))})")
    stream = sim.simulate(scenario, device=device, seed=seed)
    send_s = np.asarray(stream.send_time_s, dtype=np.float64)
    n = len(send_s)
    if duration_s is not None:
        if duration_s <= 0:
            raise KinetrackError(f"--duration must be > 0 s, got {duration_s}")
        n = int(np.searchsorted(send_s - send_s[0], duration_s, side="left")) if n else 0
    if n == 0:
        raise KinetrackError(f"scenario {scenario!r} produced no packets")
    seq = None if stream.seq is None else np.asarray(stream.seq)[:n]
    em = Emission(
        np.asarray(stream.ticks)[:n],
        np.asarray(stream.data)[:n],
        send_s[:n],
        wire_format=stream.wire_format,
        seq=seq,
        sensor_id=stream.sensor_id,
        angle=None if stream.angle is None else np.asarray(stream.angle)[:n],
    )
    return em, stream


def schedule(send_s: np.ndarray, speed: float, frame_bytes: int = FRAME_BYTES) -> np.ndarray:
    """Wall-clock start of each packet (s from stream start): ready, or when the line is free."""
    ready = (send_s - send_s[0]) / speed
    dt = frame_bytes / (BYTES_PER_S * speed)
    k = np.arange(len(ready)) * dt
    return k + np.maximum.accumulate(ready - k)


class Emulator:
    def __init__(
        self,
        emission: Emission,
        *,
        speed: float = 1.0,
        faults: FaultSpec = FaultSpec(),
        seed: int = 0,
        link: Path | None = None,
        wait_reader: bool = False,
        on_open: Callable[[str], None] | None = None,
        on_fault_log: Callable[[FaultLog], None] | None = None,
    ):
        if not speed > 0:
            from ..errors import KinetrackError

            raise KinetrackError(f"--speed must be > 0, got {speed}")
        self.emission = emission
        self.clean = emission.encode()
        self.frame_bytes = emission.frame_bytes
        if len(self.clean) != self.frame_bytes * len(emission.send_s):
            raise RuntimeError("encoder returned an unexpected length")
        self.speed = speed
        self.faults = faults
        self.rng = np.random.default_rng(faults.seed if faults.seed is not None else seed)
        self.link = link
        self.wait_reader = wait_reader
        self.on_open = on_open or (lambda path: None)
        self.on_fault_log = on_fault_log or (lambda log: None)
        self.log = FaultLog()
        self.paths: list[str] = []
        self.bytes_written = 0
        self._recent = np.zeros(0, dtype=np.int64)
        self._pty: PtyPort | None = None

    # -- pty lifecycle -------------------------------------------------------------------
    def _open(self) -> None:
        self._pty = PtyPort(self.link)
        self.paths.append(self._pty.path)
        self.on_open(self._pty.path)

    def _settle(self, timeout_s: float) -> None:
        """Give the reader time to take what is buffered, then log what it never read."""
        pty = self._pty
        deadline = time.monotonic() + timeout_s
        quiet = 0
        while time.monotonic() < deadline and quiet < 3:
            pty.drain_input()
            quiet = quiet + 1 if pty.unread_bytes() == 0 else 0
            time.sleep(0.01)
        unread = pty.unread_bytes()
        if unread:
            for off, length in runs(self._recent[-unread:]):
                self.log.add("unread", offset=off, length=length)

    def _close(self) -> None:
        if self._pty is not None:
            self._pty.close()
            self._pty = None

    # -- sending ---------------------------------------------------------------------------
    def _send(self, first: int, last: int) -> None:
        parts, offsets = [], []
        for k in range(first, last):
            off = k * self.frame_bytes
            b, o = corrupt_frame(self.clean[off : off + self.frame_bytes], off, k, self.faults, self.rng, self.log)
            parts.append(b)
            offsets.append(o)
        chunk = b"".join(parts)
        offs = np.concatenate(offsets) if offsets else np.zeros(0, dtype=np.int64)
        # A UART loses what arrives while the host's receive buffer is full.
        room = max(self.faults.rx_buffer_bytes - self._pty.unread_bytes(), 0)
        n = self._pty.write(chunk[:room]) if room else 0
        for off, length in runs(offs[n:]):
            self.log.add("overrun", offset=off, length=length)
        self.bytes_written += n
        self._recent = np.concatenate([self._recent, offs[:n]])[-_RECENT:]

    def run(self, stop: threading.Event | None = None) -> FaultLog:
        stop = stop or threading.Event()
        em = self.emission
        rel = em.send_s - em.send_s[0]
        start = schedule(em.send_s, self.speed, self.frame_bytes)
        cuts = list(self.faults.disconnects)
        self._open()
        try:
            if self.wait_reader:
                while not stop.is_set() and not self._pty.reader_present():
                    stop.wait(0.05)
                stop.wait(0.1)  # let the reader finish configuring the port
            t0 = time.monotonic()
            k, m = 0, len(rel)
            while k < m and not stop.is_set():
                if cuts and rel[k] >= cuts[0].at_s:
                    k = self._disconnect(cuts.pop(0), k, rel, t0, stop)
                    continue
                limit = m if not cuts else int(np.searchsorted(rel, cuts[0].at_s, side="left"))
                now = time.monotonic() - t0
                end = min(int(np.searchsorted(start, now, side="right")), limit)
                if end > k:
                    self._send(k, end)
                    k = end
                else:
                    self._pty.drain_input()
                    stop.wait(min(max(start[k] - now, 0.0005), 0.05))
            if self._pty is not None:
                self._settle(timeout_s=2.0)
        finally:
            self._close()
        return self.log

    def _disconnect(self, cut, k: int, rel: np.ndarray, t0: float, stop: threading.Event) -> int:
        """Unplug: the pty goes away; packets produced meanwhile are lost; then replug."""
        self._settle(timeout_s=1.0)
        self._close()
        resume = int(np.searchsorted(rel, cut.at_s + cut.for_s, side="left"))
        self.log.add(
            "disconnect",
            offset=k * self.frame_bytes,
            length=(resume - k) * self.frame_bytes,
            frames=[k, resume],
            at_s=cut.at_s,
            for_s=cut.for_s,
        )
        self.on_fault_log(self.log)
        wake = t0 + (cut.at_s + cut.for_s) / self.speed
        while not stop.is_set() and time.monotonic() < wake:
            stop.wait(min(wake - time.monotonic(), 0.05))
        if not stop.is_set():
            self._open()
        return resume


def write_json_atomic(path: Path, obj) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)
