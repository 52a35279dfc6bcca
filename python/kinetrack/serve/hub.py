"""WebSocket fan-out. Each connected client has a bounded outbox drained by its own task; a
client that cannot keep up loses live samples (never alerts: it is disconnected instead and
re-reads the alert list when it reconnects). Publishing is thread-safe (analysis workers call
it from their threads)."""

from __future__ import annotations

import asyncio
import json
import logging
from dataclasses import dataclass, field

log = logging.getLogger("kinetrack.serve.hub")
OUTBOX = 512


@dataclass(eq=False)
class Client:
    user: dict
    patients: set[str] | None  # None: every patient (admin)
    outbox: asyncio.Queue = field(default_factory=lambda: asyncio.Queue(OUTBOX))
    alerts: bool = False
    live: set[str] = field(default_factory=set)
    closed: bool = False

    def may_see(self, pid: str) -> bool:
        return self.patients is None or pid in self.patients


class Hub:
    def __init__(self) -> None:
        self.clients: set[Client] = set()
        self.loop: asyncio.AbstractEventLoop | None = None
        self.pushed = 0

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        self.loop = loop

    def wants_live(self, pid: str) -> bool:
        return any(pid in c.live for c in list(self.clients))

    def watched(self) -> set[str]:
        """Patients someone is watching live now (their analysis goes first)."""
        out: set[str] = set()
        for c in list(self.clients):
            out |= c.live
        return out

    # -- thread-safe entry points --------------------------------------------------------------
    def publish_alert(self, event: str, alert: dict, escalated_to_admins: bool = False) -> None:
        msg = json.dumps({"type": "alert", "event": event, "alert": alert}, default=str)
        self._call(self._fan_alert, alert["patient_id"], msg, escalated_to_admins)

    def publish_live(self, pid: str, msg: dict) -> None:
        self._call(self._fan_live, pid, json.dumps(msg))

    def publish_status(self, pid: str, msg: dict) -> None:
        self._call(self._fan_live, pid, json.dumps(msg))

    def _call(self, fn, *args) -> None:
        if self.loop is None or self.loop.is_closed():
            return
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self.loop:
            fn(*args)
        else:
            self.loop.call_soon_threadsafe(fn, *args)

    # -- on the loop ---------------------------------------------------------------------------
    def _fan_alert(self, pid: str, msg: str, admins: bool) -> None:
        for c in list(self.clients):
            if c.alerts and (c.may_see(pid) or (admins and c.user["role"] == "admin")):
                try:
                    c.outbox.put_nowait(msg)
                    self.pushed += 1
                except asyncio.QueueFull:
                    c.closed = True  # the sender task closes it: the client re-reads alerts
                    c.outbox.put_nowait  # noqa: B018

    def _fan_live(self, pid: str, msg: str) -> None:
        for c in list(self.clients):
            if pid in c.live:
                try:
                    c.outbox.put_nowait(msg)
                except asyncio.QueueFull:
                    pass  # live samples are droppable


async def sender(client: Client, ws) -> None:
    """Drain a client's outbox into its socket. A plain `await get()`: `asyncio.wait_for` would
    wrap every get in a task of its own on Python 3.11 — more turns of the event loop per
    message, each as long as the loop is busy (the HTTP uploads of every gateway share it). The
    socket's handler cancels this task when the client goes; a client marked closed (its outbox
    overflowed) stops after the message in hand."""
    while not client.closed:
        msg = await client.outbox.get()
        await ws.send_text(msg)
