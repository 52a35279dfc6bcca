"""Files that are either the old complete version or the new complete version, never half.

One file: written to a temporary in the same folder (so the rename cannot cross file systems),
flushed and fsynced, renamed over the target, then the folder is fsynced so the rename itself
survives a power cut (`atomic_file`, `write_bytes_atomic`, `write_json_atomic`).

Several files that belong together (`process`: tracks + QC; `report`: HTML + tables + analysis)
are committed as one unit by `Commit`: every file is first written as a temporary; then a journal
listing the renames is written atomically; then the renames are done, the folder's output
manifest (`outputs.json`: each file's sha256 and length, see `verify_outputs`) is rewritten and
the journal removed. A crash before the journal leaves the previous outputs untouched (the
temporaries are swept later); a crash after it is rolled forward by the next run or reader
(`recover`), so the folder always ends up with one consistent set.

Temporaries are named `.NAME.kt-PID-RANDOM.tmp`; `sweep_temporaries` removes those whose process
is gone (a killed run), so nothing stale accumulates.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import re
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from ..errors import FormatError

OUTPUTS_MANIFEST = "outputs.json"
JOURNAL = ".kinetrack-commit.json"
_TMP = re.compile(r"^\..+\.kt-(\d+)-[0-9a-f]+\.tmp$")
HASH_CHUNK_BYTES = 1 << 20


def temporary_name(path: Path) -> Path:
    """A fresh temporary beside `path` (same folder, owned by this process)."""
    return path.with_name(f".{path.name}.kt-{os.getpid()}-{secrets.token_hex(4)}.tmp")


def fsync_dir(folder: Path) -> None:
    """Make renames and creations in `folder` durable (no-op where directories cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP):
            raise
    finally:
        os.close(fd)


def fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def replace_durably(tmp: Path, target: Path) -> None:
    """fsync `tmp`, rename it over `target`, fsync the folder."""
    fsync_file(tmp)
    os.replace(tmp, target)
    fsync_dir(target.parent)


@contextlib.contextmanager
def atomic_path(target: Path) -> Iterator[Path]:
    """A temporary path to write `target` through (by any writer, e.g. a ParquetWriter); renamed
    into place durably if the block succeeds, removed if it fails."""
    target = Path(target)
    tmp = temporary_name(target)
    try:
        yield tmp
        replace_durably(tmp, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


@contextlib.contextmanager
def atomic_file(target: Path, mode: str = "w") -> Iterator[IO[Any]]:
    """An open temporary file that becomes `target` when the block succeeds."""
    with atomic_path(target) as tmp:
        with open(tmp, mode.replace("w", "x")) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())


def write_bytes_atomic(target: Path, data: bytes) -> None:
    with atomic_file(Path(target), "wb") as f:
        f.write(data)


def write_json_atomic(target: Path, obj: Any) -> None:
    with atomic_file(Path(target), "w") as f:
        json.dump(obj, f, indent=2)
        f.write("\n")


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(HASH_CHUNK_BYTES):
            h.update(chunk)
    return h.hexdigest()


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def sweep_temporaries(folder: Path) -> list[Path]:
    """Remove temporaries left by runs that are gone; returns what was removed."""
    folder = Path(folder)
    removed = []
    try:
        entries = list(folder.iterdir())
    except OSError:
        return removed
    for p in entries:
        m = _TMP.match(p.name)
        if m and not _pid_alive(int(m.group(1))):
            with contextlib.suppress(OSError):
                if p.is_dir() and not p.is_symlink():
                    shutil.rmtree(p)
                else:
                    p.unlink()
                removed.append(p)
    return removed


def read_outputs_manifest(folder: Path) -> dict:
    path = Path(folder) / OUTPUTS_MANIFEST
    if not path.is_file():
        return {"format": "kinetrack-outputs", "version": 1, "files": {}}
    try:
        doc = json.loads(path.read_text())
        if not isinstance(doc, dict) or not isinstance(doc.get("files"), dict):
            raise ValueError("no files table")
    except (ValueError, UnicodeDecodeError):
        raise FormatError(f"{path} is damaged; re-run the command that wrote {folder}") from None
    return doc


def recover(folder: Path) -> bool:
    """Roll an interrupted `Commit` in `folder` forward (True if there was one to finish)."""
    folder = Path(folder)
    journal = folder / JOURNAL
    if not journal.is_file():
        return False
    try:
        plan = json.loads(journal.read_text())
        renames, manifest = plan["renames"], plan["manifest"]
    except (ValueError, KeyError, TypeError, UnicodeDecodeError):
        # The journal itself is written atomically, so this is outside damage: the temporaries
        # cannot be trusted to form a set; keep the previous outputs.
        journal.unlink()
        return False
    removes = plan.get("remove", [])
    if not all(_inside(folder, n) for pair in renames for n in pair) or not all(_inside(folder, n) for n in removes):
        journal.unlink()  # names outside the folder: not a journal we wrote
        return False
    for tmp_name, name in renames:
        tmp = folder / tmp_name
        # Another process (a reader) may be finishing the same commit: a missing temporary
        # has been renamed already.
        with contextlib.suppress(FileNotFoundError):
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            os.replace(tmp, folder / name)
    for name in removes:  # the unit's files of the previous commit not in this one
        with contextlib.suppress(FileNotFoundError, IsADirectoryError):
            (folder / name).unlink()
    write_json_atomic(folder / OUTPUTS_MANIFEST, manifest)
    journal.unlink(missing_ok=True)
    fsync_dir(folder)
    return True


def _inside(folder: Path, name) -> bool:
    if not isinstance(name, str):
        return False
    full = os.path.normpath(os.path.join(folder, name))
    return full.startswith(os.path.normpath(folder) + os.sep)


class Commit:
    """Several output files of `folder` replaced as one unit.

    >>> with Commit(out) as c:
    ...     pq.write_table(table, c.path("tracks.parquet"))
    ...     c.write_json("qc.json", qc)

    On a clean exit every file appears at once (see the module docstring); on an exception none
    does and the previous outputs stay as they were."""

    def __init__(self, folder: Path, unit: str | None = None):
        """`unit` names the set (e.g. "report"): files the previous commit of the same unit
        listed and this one does not are removed with it, so a folder never mixes two sets."""
        self.folder = Path(folder)
        self.unit = unit
        self._staged: dict[str, Path] = {}
        self._dirs: list[Path] = []

    def __enter__(self) -> Commit:
        recover(self.folder)
        sweep_temporaries(self.folder)
        return self

    def path(self, name: str) -> Path:
        """Where to write output `name` (a temporary until the commit)."""
        if name in self._staged:
            return self._staged[name]
        tmp = temporary_name(self.folder / name)
        self._staged[name] = tmp
        return tmp

    def staging_dir(self) -> Path:
        """A fresh folder inside `folder` for a writer that wants a whole directory (e.g. a
        report and its assets); `adopt_tree` commits what it holds."""
        d = temporary_name(self.folder / "staging")
        d.mkdir()
        self._dirs.append(d)
        return d

    def adopt_tree(self, staging: Path) -> list[str]:
        """Commit every file under `staging` at the same relative path in `folder`."""
        names = []
        for p in sorted(staging.rglob("*")):
            if p.is_file():
                name = p.relative_to(staging).as_posix()
                self._staged[name] = p
                names.append(name)
        return names

    def write_bytes(self, name: str, data: bytes) -> None:
        with open(self.path(name), "wb") as f:
            f.write(data)

    def write_text(self, name: str, text: str) -> None:
        self.write_bytes(name, text.encode())

    def write_json(self, name: str, obj: Any) -> None:
        self.write_text(name, json.dumps(obj, indent=2) + "\n")

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                self._commit()
        finally:
            for tmp in self._staged.values():
                with contextlib.suppress(FileNotFoundError):
                    tmp.unlink()
            for d in self._dirs:
                shutil.rmtree(d, ignore_errors=True)

    def _commit(self) -> None:
        manifest = read_outputs_manifest(self.folder)
        for name, tmp in self._staged.items():
            if not tmp.is_file():
                raise FormatError(f"output {name} was never written")
            fsync_file(tmp)
        remove = []
        if self.unit is not None:
            remove = [n for n, e in manifest["files"].items() if e.get("unit") == self.unit and n not in self._staged]
            for n in remove:
                del manifest["files"][n]
        for name, tmp in self._staged.items():
            unit = self.unit if self.unit is not None else manifest["files"].get(name, {}).get("unit")
            manifest["files"][name] = {"bytes": tmp.stat().st_size, "sha256": sha256_of(tmp), "unit": unit}
        renames = [[tmp.relative_to(self.folder).as_posix(), name] for name, tmp in self._staged.items()]
        write_json_atomic(self.folder / JOURNAL, {"renames": renames, "remove": remove, "manifest": manifest})
        recover(self.folder)


def verify_outputs(folder: Path, names: list[str] | tuple[str, ...]) -> None:
    """Refuse outputs the folder's manifest does not list or whose bytes differ from it."""
    folder = Path(folder)
    if os.access(folder, os.W_OK):
        recover(folder)
    files = read_outputs_manifest(folder)["files"]
    for name in names:
        entry = files.get(name)
        path = folder / name
        if entry is None or not path.is_file():
            raise FormatError(f"{path} is not a complete output (not in {OUTPUTS_MANIFEST}); re-run the command")
        if path.stat().st_size != entry.get("bytes") or sha256_of(path) != entry.get("sha256"):
            raise FormatError(f"{path} differs from what was written (size or sha256 mismatch); re-run the command")


def check_output(file: Path) -> None:
    """For a reader of one output: refuse it if its folder's `outputs.json` does not list it or
    lists other bytes (an interrupted or foreign write). A folder without `outputs.json` (written
    before it existed) is taken as it is."""
    file = Path(file)
    if (file.parent / OUTPUTS_MANIFEST).is_file() or (file.parent / JOURNAL).is_file():
        verify_outputs(file.parent, [file.name])
