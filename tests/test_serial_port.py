"""ReconnectingPort never drops bytes it has read: not when the port fails in the same read, not
at a stop while the OS still holds received bytes."""

from __future__ import annotations

import serial

from kinetrack.source import serial_port


class SocketLikePort:
    """pyserial's socket:// semantics: `in_waiting` is 1 while readable (data or EOF), and a read
    at EOF raises."""

    def __init__(self, data: bytes, hung_up: bool = True):
        self.buf = bytearray(data)
        self.hung_up = hung_up
        self.closed = False

    @property
    def in_waiting(self) -> int:
        return 1 if (self.buf or self.hung_up) else 0

    def read(self, size: int = 1) -> bytes:
        if not self.buf:
            if self.hung_up:
                raise serial.SerialException("read failed: socket disconnected")
            return b""
        out = bytes(self.buf[:size])
        del self.buf[:size]
        return out

    def close(self) -> None:
        self.closed = True


def port_with(monkeypatch, fake) -> tuple[serial_port.ReconnectingPort, list]:
    events: list = []
    monkeypatch.setattr(serial_port, "open_port", lambda url, baudrate=0: fake)
    p = serial_port.ReconnectingPort("socket://test", on_event=lambda kind, **f: events.append(kind))
    p.reopenable = False
    p.open()
    return p, events


def test_bytes_read_before_a_hang_up_are_returned_then_the_disconnect(monkeypatch):
    data = bytes(range(256)) * 3
    p, events = port_with(monkeypatch, SocketLikePort(data))
    got = p.read()
    assert got == data  # all of it in one call, although in_waiting only says "readable"
    assert events == ["open"] and p.connected
    assert p.read() == b""
    assert events == ["open", "disconnect"] and not p.connected and p.disconnects == 1


def test_drain_at_stop_returns_what_the_os_holds_and_reports_the_hang_up_at_close(monkeypatch):
    data = b"\x00\x15" + bytes(range(200))
    p, events = port_with(monkeypatch, SocketLikePort(data))
    assert p.drain() == data
    p.close()
    assert events == ["open", "disconnect"] and p.disconnects == 1


def test_drain_of_a_live_port_does_not_wait_for_more(monkeypatch):
    fake = SocketLikePort(b"abc", hung_up=False)
    p, events = port_with(monkeypatch, fake)
    assert p.drain() == b"abc"
    assert p.drain() == b""
    p.close()
    assert events == ["open", "close"] and fake.closed and p.disconnects == 0


def test_a_read_is_at_most_max_read_bytes(monkeypatch):
    n = serial_port.MAX_READ_BYTES
    p, _ = port_with(monkeypatch, SocketLikePort(b"x" * (n + 10), hung_up=False))
    assert len(p.read()) == n and p.read() == b"x" * 10
