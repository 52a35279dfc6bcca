"""The recordings in a folder tree: every file whose content is a supported device format,
generic CSV / Parquet files when the settings give a column map, and kinetrack recording
directories (meta.json beside the samples). Each gets a stable id from its relative path and
a content hash (sha256, streamed), so a batch can tell what it has already done."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from ..io.devices import detect_format
from ..io.devices.registry import UnknownFormatError

TABLE_SUFFIXES = (".csv", ".parquet", ".pq")
HASH_BLOCK = 1 << 20


@dataclass(frozen=True)
class Item:
    id: str
    path: str
    kind: str  # device format name, or "kinetrack"


def content_hash(path: str | Path) -> str:
    p = Path(path)
    h = hashlib.sha256()
    # In a recording directory, dot-files (its lock) are not content.
    files = sorted(q for q in p.rglob("*") if q.is_file() and not q.name.startswith(".")) if p.is_dir() else [p]
    for f in files:
        if p.is_dir():
            h.update(str(f.relative_to(p)).encode() + b"\0")
        with open(f, "rb") as fh:
            while block := fh.read(HASH_BLOCK):
                h.update(block)
    return h.hexdigest()


def _id(root: Path, p: Path) -> str:
    rel = p.relative_to(root).as_posix()
    return rel.replace("/", "__")


def find_recordings(root: str | Path, with_tables: bool = False) -> tuple[list[Item], list[tuple[str, str]]]:
    """(recordings found, (path, reason) of files passed over)."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"no such folder: {root}")
    items: list[Item] = []
    passed: list[tuple[str, str]] = []
    rec_dirs = sorted(
        m.parent
        for m in root.rglob("meta.json")
        if (m.parent / "raw.bin").exists() or (m.parent / "samples.parquet").exists()
    )
    for d in rec_dirs:
        items.append(Item(_id(root, d), str(d), "kinetrack"))
    for p in sorted(root.rglob("*")):
        if not p.is_file() or any(p.is_relative_to(d) for d in rec_dirs):
            continue
        try:
            kind = detect_format(p)
        except UnknownFormatError:
            passed.append((str(p), "not a recording kinetrack reads"))
            continue
        if kind in ("csv", "parquet"):
            if not (with_tables and p.suffix.lower() in TABLE_SUFFIXES):
                passed.append((str(p), "text/table file without a column map in the settings"))
                continue
        items.append(Item(_id(root, p), str(p), kind))
    return items, passed
