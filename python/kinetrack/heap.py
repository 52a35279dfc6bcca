"""How this process's C heap (glibc malloc, which numpy uses) treats large blocks.

glibc serves a block above its mmap threshold with a fresh `mmap` and returns it with `munmap`
when freed, so every such block's pages fault in again on first touch. The threshold starts at
128 kB and only rises when the process frees a large heap block; the Rust core's buffers come
from its own allocator (mimalloc, see `crates/kinetrack-py/src/lib.rs`), so glibc never sees
those frees and every large numpy temporary of a long recording (a chunk's columns, a gait
window, a day's epochs) pays the faults again: on a week at 100 Hz that was ~2 million minor
faults and several seconds of kernel CPU. `keep_large_blocks_on_heap` fixes the threshold at
glibc's maximum (32 MiB) and keeps up to `TRIM_THRESHOLD_BYTES` of freed heap for reuse.

Called once by the processes that work through long recordings (the CLI, batch workers), not
on import: a program that embeds kinetrack keeps its own allocator settings."""

from __future__ import annotations

import ctypes
import ctypes.util
import platform

# mallopt parameter numbers (glibc malloc.h).
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024  # glibc's largest accepted value on 64-bit
TRIM_THRESHOLD_BYTES = 128 * 1024 * 1024

_done = False


def keep_large_blocks_on_heap() -> bool:
    """Set glibc's mmap and trim thresholds for this process (once); False where the C library
    is not glibc or refuses (nothing is changed then)."""
    global _done
    if _done:
        return True
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    ok = mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
    ok = mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES) == 1 and ok
    _done = ok
    return ok
