"""The service's parts wired together: storage, raw log, ingest (with its committer thread),
the bus, the analysis pool, the WebSocket hub, alerts and the periodic checks. `Service.start`
and `stop` are called from the ASGI lifespan."""

from __future__ import annotations

import asyncio
import logging
import threading
import time

import numpy as np

from .alerts import AlertService
from .analysis import AnalysisPool
from .auth import LoginLimiter
from .bus import Bus, InProcessBus
from .config import ServeConfig
from .hub import Hub
from .ingest import Ingest
from .rawlog import RawLog
from .storage import open_storage

log = logging.getLogger("kinetrack.serve")


class Service:
    def __init__(self, config: ServeConfig, bus: Bus | None = None) -> None:
        self.config = config
        config.data_dir.mkdir(parents=True, exist_ok=True)
        self.storage = open_storage(config.db_url)
        self.rawlog = RawLog(config.data_dir / "raw", config.segment_bytes)
        self.bus = bus or InProcessBus()
        self.hub = Hub()
        self.alerts = AlertService(config, self.storage, self.hub)
        self.pool = AnalysisPool(config, self.storage, self.rawlog, self.alerts)
        self.ingest = Ingest(self.storage, self.rawlog, self.bus)
        self.bus.consume(self.pool.submit)
        self.limiter = LoginLimiter(config.login_max_failures, config.login_window_s)
        self._devices: dict[str, dict | None] = {}
        self._dev_lock = threading.Lock()
        self._stop = asyncio.Event()
        self._tasks: list[asyncio.Task] = []
        self.started_at = time.time()
        self.rule_objects()  # a bad --rules fails at start, not at the first chunk

    # -- devices by token (cached: every chunk needs it) ---------------------------------------
    def device_cache_get(self, token_hash: str) -> dict | None:
        with self._dev_lock:
            if token_hash in self._devices:
                return self._devices[token_hash]
        dev = self.storage.device_by_token(token_hash)
        with self._dev_lock:
            if len(self._devices) > 100_000:
                self._devices.clear()
            self._devices[token_hash] = dev
        return dev

    def device_cache_peek(self, token_hash: str) -> tuple[bool, dict | None]:
        """(cached?, device) without touching the database."""
        with self._dev_lock:
            if token_hash in self._devices:
                return True, self._devices[token_hash]
        return False, None

    def device_cache_clear(self) -> None:
        with self._dev_lock:
            self._devices.clear()

    def rule_objects(self) -> list:
        from .live import load_rules

        return load_rules(self.config.rules)

    # -- lifecycle -----------------------------------------------------------------------------
    async def start(self) -> None:
        from . import webhooks

        self.hub.bind(asyncio.get_running_loop())
        self.ingest.start()
        self.pool.start()
        self._tasks = [
            asyncio.create_task(self._periodic()),
            asyncio.create_task(webhooks.run(self.storage, self._stop)),
        ]

    async def stop(self) -> None:
        self._stop.set()
        for t in self._tasks:
            t.cancel()
        await asyncio.to_thread(self.ingest.stop)
        await asyncio.to_thread(self.pool.stop)
        self.rawlog.close()
        self.storage.engine.dispose()

    async def _periodic(self) -> None:
        while not self._stop.is_set():
            try:
                await asyncio.to_thread(self.alerts.check)
            except Exception:  # noqa: BLE001 - the checks must keep running
                log.exception("periodic checks failed")
            try:
                await asyncio.wait_for(self._stop.wait(), timeout=self.config.health_check_s)
            except asyncio.TimeoutError:
                pass

    def metrics(self, exclude_patient: str | None = None) -> dict:
        lat = np.asarray([s for s, pid in list(self.pool.latency_s) if pid != exclude_patient], dtype=np.float64) * 1e3
        pct = {f"latency_p{p}_ms": (float(np.percentile(lat, p)) if lat.size else None) for p in (50, 90, 99)}
        return {
            "chunks_stored": self.ingest.chunks_stored,
            "bytes_stored": self.ingest.bytes_stored,
            "chunks_analysed": self.pool.chunks_analysed,
            "analysis_backlog": self.pool.backlog(),
            "analysis_errors": self.pool.errors,
            "alerts_raised": self.alerts.raised,
            "ws_clients": len(self.hub.clients),
            "ws_pushed": self.hub.pushed,
            "latency_samples": int(lat.size),
            **pct,
            "uptime_s": time.time() - self.started_at,
        }
