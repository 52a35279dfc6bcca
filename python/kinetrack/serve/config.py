"""The service's settings, one definition each (CLI flags of `kinetrack serve` map onto these)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass
class ServeConfig:
    data_dir: Path
    database_url: str | None = None  # None: SQLite (WAL) at data_dir/kinetrack.db
    token_ttl_s: float = 12 * 3600.0  # a sign-in lasts this long
    max_chunk_bytes: int = 1 << 20  # larger uploads answer 413
    signature_window_s: float = 300.0  # a chunk's Sent-At must be this close to server time
    escalate_after_s: float = 120.0  # an unacknowledged urgent alert escalates after this
    no_data_s: float = 900.0  # device health: no data for this long
    not_worn_s: float = 1800.0  # device health: non-wear for this long
    link_loss_after_s: float = 60.0  # device health: a sequence gap still open after this long
    late_after_s: float = 60.0  # an alert raised this long after its event is marked late
    checkpoint_every_s: float = (
        120.0  # session state saved this often (a dump costs 25-50 ms; a restart re-analyses ≤ 2 min)
    )
    analysis_workers: int = 2  # threads; each stream belongs to one of them
    live_max_hz: float = 25.0  # live samples on the WebSocket are decimated to this rate
    login_max_failures: int = 5  # per username and client address …
    login_window_s: float = 60.0  # … within this window, then 429
    health_check_s: float = 10.0  # how often device health and escalations are checked
    segment_bytes: int = 256 << 20  # raw log segment size before rotating
    rules: str | None = (
        None  # "module:factory": user rules (a callable returning Rule objects) besides the shipped ones
    )

    def __post_init__(self) -> None:
        self.data_dir = Path(self.data_dir)

    @property
    def db_url(self) -> str:
        return self.database_url or f"sqlite:///{self.data_dir / 'kinetrack.db'}"
