"""Serial sources: a device path or any pyserial URL, reopened when it comes back after an unplug.

pyserial flushes the OS receive buffer when it opens a port; we keep those bytes (they are the
device's data, and the decoder resynchronises anyway), so `raw.bin` holds every byte received.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import serial

from ..errors import DeviceError

BAUD = 115200
READ_TIMEOUT_S = 0.05
RETRY_S = 0.1
MAX_READ_BYTES = 1 << 16  # per read(): the recorder stores and decodes in chunks of at most this
DRAIN_MAX_S = 2.0  # at stop, read what the OS already holds for at most this long


class _KeepBufferedSerial(serial.Serial):
    """pyserial's POSIX port, minus the input flush at open."""

    _opening = False

    def open(self) -> None:
        self._opening = True
        try:
            super().open()
        finally:
            self._opening = False

    def _reset_input_buffer(self) -> None:
        if not self._opening:
            super()._reset_input_buffer()


def _describe(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return " ".join(text.split())


def open_port(url: str, baudrate: int = BAUD, timeout: float = READ_TIMEOUT_S):
    """Open `url` (a path, or loop:// socket:// spy:// ...); a DeviceError names what failed."""
    is_url = "://" in url
    if not is_url and not os.path.exists(url):
        raise DeviceError(f"port {url} does not exist")
    try:
        if is_url:
            port = serial.serial_for_url(url, baudrate=baudrate, timeout=timeout, do_not_open=True)
            # URL handlers (socket://, ...) also discard pending input at open; keep it.
            port.reset_input_buffer = lambda: None
            try:
                port.open()
            finally:
                del port.reset_input_buffer
            return port
        return _KeepBufferedSerial(url, baudrate=baudrate, timeout=timeout)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise DeviceError(f"cannot open port {url}: {_describe(exc)}") from None


Event = Callable[..., None]


class ReconnectingPort:
    """Reads chunks from a port; on disappearance it closes, keeps retrying and reports the gap.

    `on_event(kind, **fields)` gets `open`, `disconnect` (with the error) and `reconnect` (with
    `gap_s`, host seconds without a port)."""

    def __init__(self, url: str, on_event: Event | None = None, baudrate: int = BAUD, retry_s: float = RETRY_S):
        self.url = url
        # A pty never comes back under its number, but the kernel reuses the number for the
        # next pty opened, often by someone else: reopening /dev/pts/N would read a stranger's
        # stream. Only a symlink (the emulator's --link) or a real device path is reopened.
        self.reopenable = not (url.startswith("/dev/pts/") and not os.path.islink(url))
        self.baudrate = baudrate
        self.retry_s = retry_s
        self.on_event = on_event or (lambda kind, **f: None)
        self._port = None
        self._down_since: float | None = None
        self._next_try = 0.0
        self._failed: BaseException | None = None  # a failure seen after bytes were read
        self.disconnects = 0

    @property
    def connected(self) -> bool:
        return self._port is not None

    def down_for_s(self) -> float | None:
        """Host seconds since the port disappeared, or None while connected."""
        return None if self._down_since is None else time.monotonic() - self._down_since

    def open(self) -> None:
        """First open: a port that is not there is an error, not something to wait for."""
        self._port = open_port(self.url, self.baudrate)
        self.on_event("open", port=self.url)

    def read(self) -> bytes:
        """What arrived (waits at most ~READ_TIMEOUT_S); b"" while disconnected.

        Bytes already read are never dropped: when the port fails after some bytes of this call
        (a socket's EOF is "readable" to `in_waiting`), they are returned and the disconnect is
        reported on the next call, so its raw offset comes after them."""
        if self._port is None:
            self._try_reopen()
            return b""
        if self._failed is not None:
            exc, self._failed = self._failed, None
            self._lost(exc)
            return b""
        data = bytearray()
        try:
            data += self._port.read(1)
            # socket:// reports 0/1 (readable or not), a tty the exact count: read until empty.
            while data and len(data) < MAX_READ_BYTES:
                waiting = self._port.in_waiting
                if not waiting:
                    break
                data += self._port.read(min(waiting, MAX_READ_BYTES - len(data)))
        except (serial.SerialException, OSError) as exc:
            if not data:
                self._lost(exc)
                return b""
            self._failed = exc
        return bytes(data)

    def drain(self, max_s: float = DRAIN_MAX_S) -> bytes:
        """At stop: the bytes the OS already holds for us (they arrived before the stop, so
        they are data), without waiting for more."""
        out = bytearray()
        deadline = time.monotonic() + max_s
        while self._port is not None and self._failed is None and time.monotonic() < deadline:
            try:
                waiting = self._port.in_waiting
            except (serial.SerialException, OSError) as exc:
                self._lost(exc)
                break
            if not waiting:
                break
            chunk = self.read()
            if not chunk:
                break
            out += chunk
        return bytes(out)

    def _lost(self, exc: BaseException) -> None:
        try:
            self._port.close()
        except Exception:  # a vanished device may fail to close; it is gone either way
            pass
        self._port = None
        self._down_since = time.monotonic()
        self.disconnects += 1
        self.on_event("disconnect", port=self.url, error=_describe(exc), will_reopen=self.reopenable)

    def _try_reopen(self) -> None:
        if not self.reopenable:
            time.sleep(READ_TIMEOUT_S)
            return
        now = time.monotonic()
        if now < self._next_try:
            time.sleep(min(self._next_try - now, READ_TIMEOUT_S))
            return
        self._next_try = now + self.retry_s
        try:
            self._port = open_port(self.url, self.baudrate)
        except DeviceError:
            time.sleep(min(self.retry_s, READ_TIMEOUT_S))
            return
        gap = time.monotonic() - (self._down_since or now)
        self._down_since = None
        self.on_event("reconnect", port=self.url, gap_s=round(gap, 6))

    def close(self) -> None:
        if self._failed is not None:  # the port had failed after the last bytes were returned
            exc, self._failed = self._failed, None
            self._lost(exc)
        if self._port is not None:
            try:
                self._port.close()
            finally:
                self._port = None
            self.on_event("close", port=self.url)
