"""Storage behind one interface: `Storage` (in `sql.py`), opened by URL with `open_storage`.

The embedded default is SQLite in WAL mode (`sqlite:///DIR/kinetrack.db`) next to the raw chunk
files (`serve.rawlog`). The same SQLAlchemy Core statements run on PostgreSQL
(`postgresql+psycopg://…`): the only dialect-specific parts are insert-or-ignore / upsert
(`base.StorageBase._insert`) and connection set-up (`open_storage`)."""

from __future__ import annotations

from .base import Page
from .sql import Storage, open_storage

__all__ = ["Page", "Storage", "open_storage"]
