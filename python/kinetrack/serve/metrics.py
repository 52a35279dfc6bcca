"""Prometheus metrics of the service's roles (`prometheus-client`), served on `/metrics`:

* `kinetrack_chunks_ingested_total`, `kinetrack_ingest_bytes_total` — the ingest rate;
* `kinetrack_patient_lag_chunks{patient}` — chunks acknowledged but not yet analysed, per
  patient, and `kinetrack_analysis_backlog` — chunks queued on this worker;
* `kinetrack_alert_latency_seconds` — from a chunk's arrival to its alerts stored (histogram);
* `kinetrack_worker_patients{worker}` — how many patients this worker owns, and
  `kinetrack_takeovers_total` — leases taken (start, rebalance, a dead worker's patients).

Each process has its own registry (a role's metrics, not the whole cluster's); Prometheus sums
them across processes."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest
from prometheus_client.exposition import CONTENT_TYPE_LATEST

LATENCY_BUCKETS_S = (0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0)


class Metrics:
    def __init__(self, role: str) -> None:
        self.role = role
        self.registry = CollectorRegistry()
        r = self.registry
        self.chunks = Counter("kinetrack_chunks_ingested", "chunks stored and acknowledged", registry=r)
        self.bytes = Counter("kinetrack_ingest_bytes", "bytes of chunks stored", registry=r)
        self.lag = Gauge("kinetrack_patient_lag_chunks", "acknowledged minus analysed chunks", ["patient"], registry=r)
        self.backlog = Gauge("kinetrack_analysis_backlog", "chunks queued for analysis on this worker", registry=r)
        self.latency = Histogram(
            "kinetrack_alert_latency_seconds",
            "chunk arrival to its analysis and alerts stored",
            buckets=LATENCY_BUCKETS_S,
            registry=r,
        )
        self.owned = Gauge("kinetrack_worker_patients", "patients this worker owns", ["worker"], registry=r)
        self.takeovers = Counter("kinetrack_takeovers", "patient leases taken by this worker", registry=r)
        self.alerts = Counter("kinetrack_alerts_raised", "new alerts stored (exactly once each)", ["rule"], registry=r)

    def exposition(self) -> tuple[bytes, str]:
        return generate_latest(self.registry), CONTENT_TYPE_LATEST
