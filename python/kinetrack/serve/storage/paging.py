"""Keyset pagination: a cursor is the (url-safe base64 JSON of the) sort key of the last row
of a page; the next page starts strictly after it. Stable under inserts, no OFFSET scans."""

from __future__ import annotations

import base64
import json

from sqlalchemy import tuple_

from ...errors import KinetrackError

MAX_LIMIT = 1000


class BadCursor(KinetrackError):
    """A cursor that is not one this server handed out."""


def encode(values: list) -> str:
    return base64.urlsafe_b64encode(json.dumps(values, separators=(",", ":")).encode()).decode().rstrip("=")


def decode(cursor: str, n: int) -> list:
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4))
        values = json.loads(raw)
    except (ValueError, UnicodeDecodeError) as exc:
        raise BadCursor("cursor is not valid") from exc
    if not isinstance(values, list) or len(values) != n or not all(isinstance(v, (str, int, float)) for v in values):
        raise BadCursor("cursor is not valid")
    return values


def apply(stmt, cols: list, cursor: str | None, limit: int):
    """Order by `cols` ascending, start after `cursor`, fetch one more than `limit`."""
    if cursor:
        values = decode(cursor, len(cols))
        stmt = stmt.where(tuple_(*cols) > tuple_(*values)) if len(cols) > 1 else stmt.where(cols[0] > values[0])
    return stmt.order_by(*cols).limit(limit + 1)


def split(rows: list, keys: list[str], limit: int) -> tuple[list, str | None]:
    """The page and the cursor of the next one (None at the end)."""
    if len(rows) <= limit:
        return rows, None
    rows = rows[:limit]
    last = rows[-1]
    return rows, encode([last[k] for k in keys])
