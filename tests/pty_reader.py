"""Read a pty slave until the emulator closes it (EIO), like a minimal serial reader: one loop
for the emulator tests of both wire formats."""

from __future__ import annotations

import errno
import os
import select
import time
from collections.abc import Callable


def drain_pty(fd: int, until_s: float = 30.0, writer_alive: Callable[[], bool] = lambda: True) -> bytes:
    """Everything readable from `fd` until EOF / EIO, `until_s` passes, or nothing is pending
    while `writer_alive()` is false. Closes `fd`."""
    out = bytearray()
    deadline = time.monotonic() + until_s
    try:
        while time.monotonic() < deadline:
            r, _, _ = select.select([fd], [], [], 0.2)
            if not r:
                if not writer_alive():
                    break
                continue
            try:
                chunk = os.read(fd, 65536)
            except OSError as exc:
                if exc.errno == errno.EIO:  # the emulator closed the pty
                    break
                raise
            if not chunk:
                break
            out += chunk
    finally:
        os.close(fd)
    return bytes(out)
