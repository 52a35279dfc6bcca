"""One writer at a time per recording and per output folder (advisory `fcntl.flock`).

The lock is a file `.kinetrack.lock` in the folder holding the writer's pid and command, so a
refused second run can say who holds it. The kernel drops a flock when its holder dies (even by
kill -9), so a crashed run never leaves a folder locked. Readers of a folder they cannot write
(e.g. a read-only data set) skip the lock: no writer can be there either.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from ..errors import KinetrackError

LOCK_FILE = ".kinetrack.lock"
POLL_S = 0.1


class LockedError(KinetrackError):
    """Another kinetrack run is writing this folder."""


def _holder(path: Path) -> str:
    try:
        doc = json.loads(path.read_text() or "{}")
        return f"pid {doc.get('pid')}, `{doc.get('command')}`"
    except (OSError, ValueError):
        return "another run"


@contextlib.contextmanager
def folder_lock(folder: Path, *, shared: bool = False, wait_s: float = 0.0, what: str = "folder") -> Iterator[None]:
    """Hold the folder's lock for the block: exclusive for a writer, `shared` for a reader.
    Waits up to `wait_s` seconds, then refuses with a `LockedError` naming the holder."""
    folder = Path(folder)
    path = folder / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        if shared and exc.errno in (errno.EACCES, errno.EROFS, errno.EPERM):
            yield  # read-only folder: nobody can be writing it
            return
        raise
    try:
        mode = (fcntl.LOCK_SH if shared else fcntl.LOCK_EX) | fcntl.LOCK_NB
        deadline = time.monotonic() + max(wait_s, 0.0)
        while True:
            try:
                fcntl.flock(fd, mode)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    raise LockedError(
                        f"{what} {folder} is being written by another kinetrack run ({_holder(path)}); "
                        "wait for it to finish or choose another folder"
                    ) from None
                time.sleep(POLL_S)
        if not shared:
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps({"pid": os.getpid(), "command": " ".join(sys.argv)}).encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the flock
