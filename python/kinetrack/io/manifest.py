"""The manifest of a finalised recording (`manifest.json`): length and sha256 of its files.

`record` writes it at finalise, hashing raw.bin as the bytes arrive (no second read), and
`decode` updates the samples.parquet entry when it rebuilds the table. `verify` compares the
files on disk with it and says what differs, so `decode`/`process` can report it and so
samples.parquet is trusted only when it is the table of exactly these raw bytes.

An unfinalised (crashed) recording has no manifest: its raw bytes are all there is.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..errors import FormatError
from .atomic import sha256_of, write_json_atomic

MANIFEST = "manifest.json"
MANIFEST_FORMAT = "kinetrack-recording-manifest"
MANIFEST_VERSION = 1


def entry(path: Path) -> dict:
    return {"bytes": Path(path).stat().st_size, "sha256": sha256_of(path)}


def write_manifest(folder: Path, files: dict[str, dict]) -> None:
    write_json_atomic(Path(folder) / MANIFEST, {"format": MANIFEST_FORMAT, "version": MANIFEST_VERSION, "files": files})


def read_manifest(folder: Path) -> dict | None:
    """The manifest's file table, None when there is none; a damaged one is an error."""
    path = Path(folder) / MANIFEST
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError):
        raise FormatError(f"{path} is damaged (not JSON); the recording's integrity cannot be checked") from None
    files = doc.get("files") if isinstance(doc, dict) else None
    ok = (
        isinstance(files, dict)
        and doc.get("format") == MANIFEST_FORMAT
        and all(
            isinstance(v, dict) and isinstance(v.get("bytes"), int) and isinstance(v.get("sha256"), str)
            for v in files.values()
        )
    )
    if not ok:
        raise FormatError(f"{path} is not a {MANIFEST_FORMAT} (format, files with bytes and sha256)")
    return files


def update_manifest(folder: Path, name: str) -> None:
    """Record `name`'s current length and hash (after a rebuild); no-op without a manifest."""
    files = read_manifest(folder)
    if files is not None:
        files[name] = entry(Path(folder) / name)
        write_manifest(folder, files)


def verify(folder: Path, names: tuple[str, ...] | None = None) -> dict:
    """Compare the files with the manifest: {"status": "verified" | "damaged" | "absent",
    "files": {name: "ok" | problem}}; a damaged file is reported, not raised."""
    folder = Path(folder)
    files = read_manifest(folder)
    if files is None:
        return {"status": "absent", "files": {}, "note": "no manifest (recording not finalised)"}
    report: dict[str, str] = {}
    for name, want in files.items():
        if names is not None and name not in names:
            continue
        path = folder / name
        if not path.is_file():
            report[name] = "missing"
            continue
        size = os.stat(path).st_size
        if size != want["bytes"]:
            more = "appended" if size > want["bytes"] else "missing"
            report[name] = f"{size} bytes, manifest {want['bytes']} ({abs(size - want['bytes'])} bytes {more})"
        elif sha256_of(path) != want["sha256"]:
            report[name] = "sha256 differs from the manifest (bytes changed in place)"
        else:
            report[name] = "ok"
    status = "verified" if all(v == "ok" for v in report.values()) else "damaged"
    return {"status": status, "files": report}
