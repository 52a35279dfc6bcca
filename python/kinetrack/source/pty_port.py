"""A pseudo-terminal that stands in for the device's serial port.

The emulator keeps the slave end open itself, so the pty survives a reader that closes and
reopens it, and so it can ask how many bytes the reader has not yet taken (FIONREAD): that is how
it models the UART's finite receive buffer (a pty would otherwise buffer without limit).
"""

from __future__ import annotations

import errno
import fcntl
import os
import struct
import termios
import tty
from pathlib import Path


class PtyPort:
    def __init__(self, link: Path | None = None):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)
        self.link = link
        if link is not None:
            # Replace atomically so a reader polling the link never sees a dangling half-state.
            tmp = link.with_name(link.name + ".tmp")
            if tmp.is_symlink() or tmp.exists():
                tmp.unlink()
            os.symlink(self.path, tmp)
            os.replace(tmp, link)

    def unread_bytes(self) -> int:
        """Bytes in the reader's line buffer that it has not read yet."""
        raw = fcntl.ioctl(self.slave, termios.FIONREAD, b"\0\0\0\0")
        return struct.unpack("i", raw)[0]

    def write(self, data: bytes) -> int:
        """Write without blocking; returns how many bytes the pty accepted."""
        try:
            return os.write(self.master, data)
        except BlockingIOError:
            return 0
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EIO):
                return 0
            raise

    def drain_input(self) -> None:
        """Discard what the reader wrote to us (a device ignores host-to-device bytes)."""
        try:
            while os.read(self.master, 4096):
                pass
        except (BlockingIOError, OSError):
            pass

    def reader_present(self) -> bool:
        """Whether another process has the slave open (Linux: scan /proc/*/fd)."""
        own = os.getpid()
        proc = Path("/proc")
        for entry in proc.iterdir():
            if not entry.name.isdigit() or int(entry.name) == own:
                continue
            try:
                for fd in (entry / "fd").iterdir():
                    try:
                        if os.readlink(fd) == self.path:
                            return True
                    except OSError:
                        continue
            except OSError:
                continue
        return False

    def close(self) -> None:
        if self.link is not None:
            try:
                if self.link.is_symlink() and os.readlink(self.link) == self.path:
                    self.link.unlink()
            except OSError:
                pass
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass
