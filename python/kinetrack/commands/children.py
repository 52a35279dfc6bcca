"""Child processes that die with their parent.

A command that starts helpers (`demo`: emulator + recorder) starts each in its own process
group with the parent-death signal set (`PR_SET_PDEATHSIG` through prctl), so a parent killed by
any signal, even SIGKILL, takes its children with it, and `stop` signals the whole group (a
helper's own children included). `terminate_on_sigterm` turns SIGTERM into the same clean exit
as Ctrl-C, so the parent's `finally` blocks stop the children on an ordinary kill too.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys

PR_SET_PDEATHSIG = 1


def _preexec(parent_pid: int) -> None:
    os.setpgid(0, 0)
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def popen(cmd: list[str], **kwargs) -> subprocess.Popen:
    """subprocess.Popen whose child dies with this process (own group + parent-death signal)."""
    parent = os.getpid()
    return subprocess.Popen(cmd, preexec_fn=lambda: _preexec(parent), **kwargs)


def signal_group(proc: subprocess.Popen, sig: int) -> None:
    """Send `sig` to the child's whole process group (it leads it)."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, sig)


def stop(proc: subprocess.Popen, grace_s: float) -> None:
    """SIGTERM to the group, then SIGKILL if it does not exit within `grace_s`."""
    if proc.poll() is None:
        signal_group(proc, signal.SIGTERM)
        try:
            proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            pass
    signal_group(proc, signal.SIGKILL)  # stragglers of the group, whatever the leader did
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=grace_s)


def terminate_on_sigterm() -> None:
    """SIGTERM raises KeyboardInterrupt (exit 130 through the CLI), so cleanup runs."""

    def handler(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)
