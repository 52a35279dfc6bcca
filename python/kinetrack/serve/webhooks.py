"""Webhook delivery: every event is queued in storage per matching webhook, POSTed with
`X-Kinetrack-Timestamp` and `X-Kinetrack-Signature: sha256=HMAC-SHA256(secret, timestamp.body)`,
and retried with exponential backoff until a 2xx (or `MAX_ATTEMPTS`)."""

from __future__ import annotations

import asyncio
import hashlib
import hmac
import logging
import time

import httpx

from .storage import Storage

log = logging.getLogger("kinetrack.serve.webhooks")
BACKOFF_S = (1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0)
MAX_ATTEMPTS = len(BACKOFF_S) + 1
TIMEOUT_S = 5.0


def signature(secret: str, timestamp: str, body: bytes) -> str:
    return "sha256=" + hmac.new(secret.encode(), timestamp.encode() + b"." + body, hashlib.sha256).hexdigest()


async def deliver_due(storage: Storage, client: httpx.AsyncClient) -> int:
    due = await asyncio.to_thread(storage.due_deliveries, time.time())
    sent = 0
    for d in due:
        body = d["body"].encode() if isinstance(d["body"], str) else d["body"]
        ts = str(int(time.time()))
        headers = {
            "Content-Type": "application/json",
            "X-Kinetrack-Timestamp": ts,
            "X-Kinetrack-Signature": signature(d["secret"], ts, body),
        }
        try:
            r = await client.post(d["url"], content=body, headers=headers, timeout=TIMEOUT_S)
            ok, status = 200 <= r.status_code < 300, f"HTTP {r.status_code}"
        except httpx.HTTPError as exc:
            ok, status = False, f"{type(exc).__name__}: {exc}"
        attempts = int(d["attempts"]) + 1
        if ok:
            sent += 1
            nxt = None
        elif attempts >= MAX_ATTEMPTS:
            status, nxt = f"gave up after {attempts} attempts: {status}", time.time() + 10 * 365 * 86400
        else:
            nxt = time.time() + BACKOFF_S[attempts - 1]
        await asyncio.to_thread(storage.mark_delivery, d["id"], delivered=ok, status=status, next_at=nxt)
    return sent


async def run(storage: Storage, stop: asyncio.Event, every_s: float = 0.5) -> None:
    async with httpx.AsyncClient() as client:
        while not stop.is_set():
            try:
                await deliver_due(storage, client)
            except Exception:  # noqa: BLE001 - the loop must survive a bad row or a DB hiccup
                log.exception("webhook delivery failed")
            try:
                await asyncio.wait_for(stop.wait(), timeout=every_s)
            except asyncio.TimeoutError:
                pass
