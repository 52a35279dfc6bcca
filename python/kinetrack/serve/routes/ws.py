"""The WebSocket: alerts of every patient the user may see, live samples of one patient."""

from __future__ import annotations

import asyncio
import json

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from ..hub import Client, sender
from ..problems import Problem
from .deps import COOKIE, audit, user_from_token, visible_ids, visible_patient

router = APIRouter()


@router.websocket("/ws")
async def socket(ws: WebSocket) -> None:
    s = ws.app.state.svc
    token = ws.query_params.get("token") or ws.cookies.get(COOKIE)
    try:
        user = await asyncio.to_thread(user_from_token, s, token)
    except Problem as exc:
        # Accept, then close with 4401: a browser sees the reason (a refused handshake is opaque).
        await ws.accept()
        await ws.close(code=4401, reason=exc.code)
        return
    await ws.accept()
    ids = await asyncio.to_thread(visible_ids, s, user)
    client = Client(user=user, patients=None if ids is None else set(ids))
    s.hub.clients.add(client)
    task = asyncio.create_task(sender(client, ws))
    client.outbox.put_nowait(json.dumps({"type": "hello", "user": user["username"], "role": user["role"]}))
    try:
        while True:
            raw = await ws.receive_text()
            try:
                msg = json.loads(raw)
                kind, topics = msg.get("type"), msg.get("topics") or []
            except (ValueError, AttributeError):
                client.outbox.put_nowait(json.dumps({"type": "error", "detail": "messages are JSON objects"}))
                continue
            if kind == "ping":
                client.outbox.put_nowait(json.dumps({"type": "pong"}))
                continue
            if kind not in ("subscribe", "unsubscribe") or not isinstance(topics, list):
                client.outbox.put_nowait(json.dumps({"type": "error", "detail": f"unknown message type {kind!r}"}))
                continue
            pid = msg.get("patient_id")
            on = kind == "subscribe"
            if "alerts" in topics:
                client.alerts = on
            if "live" in topics:
                try:
                    await asyncio.to_thread(visible_patient, s, user, str(pid))
                except Problem as exc:
                    client.outbox.put_nowait(json.dumps({"type": "error", "detail": exc.detail}))
                    continue
                (client.live.add if on else client.live.discard)(str(pid))
                if on:
                    await asyncio.to_thread(audit, s, user, "patient.live", str(pid))
            client.outbox.put_nowait(json.dumps({"type": kind + "d", "topics": topics, "patient_id": pid}))
    except WebSocketDisconnect:
        pass
    finally:
        client.closed = True
        s.hub.clients.discard(client)
        task.cancel()
