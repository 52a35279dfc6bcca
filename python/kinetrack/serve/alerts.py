"""The alert side of the service: what happens to an alert after a rule raised it (push over
WebSocket, webhook queue), its lifecycle (acknowledge, resolve, snooze — each with who, when and
a note), escalation of unacknowledged urgent alerts, and the device-health checks that raise
alerts of their own (no data, a sequence gap that stays open). Live samples to subscribed
clients also leave from here (decimated)."""

from __future__ import annotations

import json
import time

import numpy as np

from . import views
from .config import ServeConfig
from .hub import Hub
from .storage import Storage
from .storage.base import canonical_json

HEALTH_RULES = ("no_data", "not_worn", "link_loss")


class AlertService:
    def __init__(self, config: ServeConfig, storage: Storage, hub: Hub) -> None:
        self.config, self.storage, self.hub = config, storage, hub
        self.raised = 0

    # -- new alerts ----------------------------------------------------------------------------
    def announce(self, new_alerts: list[dict]) -> None:
        for a in new_alerts:
            self.raised += 1
            view = views.alert(a)
            self.hub.publish_alert("new", view)
            self.storage.enqueue_deliveries("alert.new", json.dumps({"type": "alert.new", "alert": view}))

    def analysed(self, worker, out, new_alerts: list[dict], status: dict) -> None:
        """Called by the analysis worker after a chunk's outputs are stored."""
        self.announce(new_alerts)
        smp = out.samples
        if smp is not None and len(smp) and self.hub.wants_live(worker.patient_id):
            n = len(smp)
            span = float(smp.time_s[-1] - smp.time_s[0]) if n > 1 else 0.0
            keep = max(1, int(round(span * self.config.live_max_hz)) + 1)
            idx = np.unique(np.linspace(0, n - 1, min(n, keep)).round().astype(int))
            t = smp.time_s[idx]
            self.hub.publish_live(
                worker.patient_id,
                {
                    "type": "live",
                    "patient_id": worker.patient_id,
                    "device_time_s": float(smp.time_s[-1]),
                    "t": np.round(t, 4).tolist(),
                    "t_utc": np.round(worker.start_utc + t, 3).tolist(),
                    "acc": np.round(smp.acc_m_s2[idx], 4).tolist(),
                    "gyr": np.round(smp.gyr_rad_s[idx], 4).tolist(),
                    "quat": np.round(smp.quat[idx], 5).tolist(),
                    "down": np.round(smp.down_sensor[idx], 4).tolist(),
                    "posture": status.get("posture"),
                    "enmo_mg": status.get("enmo_mg"),
                    "posture_now": status.get("posture_now"),
                    "enmo_mg_now": status.get("enmo_mg_now"),
                    "sent_at": time.time(),
                    # Wall-clock instants (unix s) of the newest sample's way through the server:
                    # its chunk's upload arrived, analysis began, the session was done.
                    "timing": {
                        "arrived": worker.arrived_at,
                        "fed": worker.fed_at[0] if worker.fed_at else None,
                        "analysed": worker.fed_at[1] if worker.fed_at else None,
                    },
                },
            )

    def raise_health(
        self, pid: str, did: str | None, rule: str, severity: str, message: str, event_time: float, data: dict
    ) -> None:
        now = time.time()
        row = {
            "patient_id": pid,
            "device_id": did,
            "rule": rule,
            "severity": severity,
            "message": message,
            "event_time": event_time,
            "time_s": None,
            "raised_at": now,
            "late": False,
            "state": "new",
            "data": canonical_json(data),
        }
        new = self.storage.store_outputs(epochs=[], events=[], days=[], completeness=[], alerts=[row], checkpoint=None)
        self.announce(new)

    # -- lifecycle -----------------------------------------------------------------------------
    def act(self, aid: int, by: str, action: str, note: str, minutes: float | None = None) -> dict:
        now = time.time()
        values: dict = {}
        if action == "acknowledged":
            values = {"state": "acknowledged", "acknowledged_by": by, "acknowledged_at": now}
        elif action == "resolved":
            values = {"state": "resolved", "resolved_by": by, "resolved_at": now}
        elif action == "snoozed":
            values = {"snoozed_until": now + 60.0 * float(minutes or 0)}
        a = self.storage.change_alert(aid, by, action, note, **values)
        view = views.alert(a)
        self.hub.publish_alert(action, view)
        self.storage.enqueue_deliveries(f"alert.{action}", json.dumps({"type": f"alert.{action}", "alert": view}))
        return a

    # -- periodic checks -----------------------------------------------------------------------
    def check(self, now: float | None = None) -> None:
        now = time.time() if now is None else now
        for a in self.storage.due_escalations(now, self.config.escalate_after_s):
            a = self.storage.change_alert(
                a["id"],
                "system",
                "escalated",
                f"not acknowledged within {self.config.escalate_after_s:g} s",
                escalated_at=now,
            )
            view = views.alert(a)
            self.hub.publish_alert("escalated", view, escalated_to_admins=True)
            self.storage.enqueue_deliveries("alert.escalated", json.dumps({"type": "alert.escalated", "alert": view}))
        for s in self.storage.list_streams():
            last = s["last_chunk_at"]
            if last is not None and now - last >= self.config.no_data_s:
                newer = [x for x in self.storage.list_streams(did=s["device_id"]) if (x["last_chunk_at"] or 0) > last]
                if not newer:
                    self.raise_health(
                        s["patient_id"],
                        s["device_id"],
                        "no_data",
                        "warning",
                        f"no data for {self.config.no_data_s / 60:.0f} min",
                        last,
                        {"stream": s["stream"]},
                    )
        for g in self.storage.open_gaps_all():
            if now - g["detected_at"] >= self.config.link_loss_after_s:
                srow = self.storage.get_stream(g["device_id"], g["stream"])
                if srow is not None:
                    self.raise_health(
                        srow["patient_id"],
                        g["device_id"],
                        "link_loss",
                        "warning",
                        f"chunks {g['from_seq']}..{g['to_seq']} missing for {self.config.link_loss_after_s:g} s",
                        g["detected_at"],
                        {"stream": g["stream"], "from_seq": g["from_seq"], "to_seq": g["to_seq"]},
                    )
