"""millipcd.heap: freed memory stays in the process (glibc), measured with glibc's own mallinfo2."""

import json
import platform
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc",
                                reason="not applicable: glibc only (mallopt)")

# In a subprocess: the setting is for the whole process, and the test process should not depend on it.
_PROBE = r"""
import ctypes, json, sys
import numpy as np
from millipcd.heap import retain_freed_memory

class MallInfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                               "fsmblks", "uordblks", "fordblks", "keepcost")]
libc = ctypes.CDLL(None)
libc.mallinfo2.restype = MallInfo2
retained = [retain_freed_memory(), retain_freed_memory()] if sys.argv[1] == "retain" else []
a = np.ones(64 << 20, dtype=np.uint8)            # 64 MB: above glibc's largest mmap threshold
mmapped = libc.mallinfo2().hblkhd
del a
print(json.dumps({"retained": retained, "mmapped_while_alive": mmapped, "free_in_heap_after": libc.mallinfo2().fordblks}))
"""


def _probe(mode: str) -> dict:
    out = subprocess.run([sys.executable, "-c", _PROBE, mode], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_large_blocks_come_from_the_heap_and_stay_there():
    default, kept = _probe("default"), _probe("retain")
    assert default["mmapped_while_alive"] >= 64 << 20        # glibc's default: its own mmap ...
    assert default["free_in_heap_after"] < 64 << 20          # ... unmapped on free
    assert kept["retained"] == [True, True]                  # idempotent
    assert kept["mmapped_while_alive"] < 64 << 20            # from the heap ...
    assert kept["free_in_heap_after"] >= 64 << 20            # ... and kept there for the next step
