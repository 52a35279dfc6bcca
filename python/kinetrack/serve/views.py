"""Rows as the API shows them (API.md): ISO-8601 UTC times, no internal columns (hashes)."""

from __future__ import annotations

from datetime import datetime, timezone


def iso(t: float | None) -> str | None:
    if t is None:
        return None
    return datetime.fromtimestamp(t, timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def alert(a: dict) -> dict:
    out = {
        "id": a["id"],
        "patient_id": a["patient_id"],
        "device_id": a.get("device_id"),
        "rule": a["rule"],
        "severity": a["severity"],
        "message": a["message"],
        "event_time": iso(a["event_time"]),
        "time_s": a.get("time_s"),
        "raised_at": iso(a["raised_at"]),
        "late": bool(a["late"]),
        "state": a["state"],
        "snoozed_until": iso(a.get("snoozed_until")),
        "escalated_at": iso(a.get("escalated_at")),
        "acknowledged_by": a.get("acknowledged_by"),
        "acknowledged_at": iso(a.get("acknowledged_at")),
        "resolved_by": a.get("resolved_by"),
        "resolved_at": iso(a.get("resolved_at")),
        "data": a.get("data") or {},
    }
    if "history" in a:
        out["history"] = [
            {"at": iso(h["at"]), "by": h["by"], "action": h["action"], "note": h["note"]} for h in a["history"]
        ]
    return out


def user(u: dict) -> dict:
    return {
        "username": u["username"],
        "display_name": u["display_name"],
        "role": u["role"],
        "disabled": bool(u["disabled"]),
        "created_at": iso(u["created_at"]),
    }


def device(d: dict, streams: list[dict] | None = None, gaps=None) -> dict:
    return {
        "id": d["id"],
        "patient_id": d["patient_id"],
        "label": d["label"],
        "created_at": iso(d["created_at"]),
        "revoked": bool(d["revoked"]) or d.get("token_hash") is None,
        "last_seen_at": iso(d.get("last_seen_at")),
        "last_heartbeat_at": iso(d.get("last_heartbeat_at")),
        "streams": [
            {
                "stream": s["stream"],
                "ack_seq": s["ack_seq"],
                "next_offset": s["next_offset"],
                "last_chunk_at": iso(s.get("last_chunk_at")),
                "start_utc": iso(s.get("start_utc")),
            }
            for s in (streams or [])
        ],
    }


def epoch(e: dict) -> dict:
    return {
        "kind": e["kind"],
        "time": iso(e["time_utc"]),
        "time_s": e["time_s"],
        "epoch_s": e["epoch_s"],
        "data": e["data"],
    }


def event(e: dict) -> dict:
    return {"id": e["id"], "kind": e["kind"], "time": iso(e["time_utc"]), "time_s": e["time_s"], "data": e["data"]}


def audit(a: dict) -> dict:
    return {
        "id": a["id"],
        "at": iso(a["at"]),
        "actor": a["actor"],
        "action": a["action"],
        "patient_id": a["patient_id"],
        "detail": a["detail"],
        "prev_hash": a["prev_hash"],
        "hash": a["hash"],
    }
