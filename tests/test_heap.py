"""The process heap setting behind long recordings: with `keep_large_blocks_on_heap`, freed
large numpy blocks are reused instead of mapped and faulted in again on every allocation."""

import platform
import subprocess
import sys

import pytest

CHILD = """
import resource, sys
import numpy as np
if sys.argv[1] == "1":
    from kinetrack.heap import keep_large_blocks_on_heap
    assert keep_large_blocks_on_heap()
f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(30):
    # A chunk's few large temporaries, freed together (12 MB each, 36 MB at once).
    a, b, c = np.ones(1_500_000), np.ones(1_500_000), np.ones(1_500_000)
    del a, b, c
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
"""


def _faults(setting: str) -> int:
    out = subprocess.run([sys.executable, "-c", CHILD, setting], capture_output=True, text=True, check=True)
    return int(out.stdout.strip())


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the setting is glibc's (mallopt)")
def test_large_blocks_are_reused_not_faulted_in_again():
    default, kept = _faults("0"), _faults("1")
    pages_per_round = 3 * 12_000_000 // 4096
    # Default glibc: 36 MB freed at the heap's top is over its trim threshold (twice the raised
    # mmap threshold), so part of it goes back to the kernel and faults in again every round.
    assert default > 2 * pages_per_round
    # Kept on the heap: the freed blocks are reused, their pages are already there.
    assert kept < pages_per_round / 2
    assert default > 5 * kept


def test_second_call_is_a_no_op():
    from kinetrack.heap import keep_large_blocks_on_heap

    first = keep_large_blocks_on_heap()
    assert keep_large_blocks_on_heap() == first
