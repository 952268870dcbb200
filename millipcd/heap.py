"""Keeping freed memory in the process, so that a training step's large buffers are reused, not refaulted.

glibc serves every allocation above its mmap threshold (at most 32 MB) with a fresh ``mmap`` and returns it
to the kernel on ``free``. A paper-preset training step allocates and frees hundreds of MB of such tensors
(gathered neighbour rows, activations and their gradients), so every step paid the page faults of first
touching all of them again: 7-10 % of the step on the 2-core machine (batch 16, idle, runs with and without
it one after the other: ``benchmarks/bench_model.py``'s Gaussian batch 3.03 -> 2.83 s, 16 real patches
3.43 -> 3.10 s). Turning glibc's
mmap off and its heap trimming down keeps freed memory in the heap for the next step, which is what
PyTorch's CUDA caching allocator does on the GPU and what jemalloc/tcmalloc preloads do on CPU, without a
preload. The price: the process holds its peak (2.0 GB for that step, against a 1.8 GB peak and 1.4 GB
between steps without).

It changes the whole process's malloc from then on (the heap keeps its peak), so it is for processes
that do heavy numerical work: the ``millipcd train`` command (``millipcd/cli/train.py``) calls it at its
entry point; library code never does, so call it yourself for other loops.
"""

from __future__ import annotations

import ctypes
import platform
import sys

_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4   # glibc <malloc.h>
_retained = False


def retain_freed_memory() -> bool:
    """Make glibc keep freed memory for reuse (no mmap for large blocks, no heap trimming); idempotent.

    Returns whether it is in effect: False off Linux/glibc (macOS, Windows, musl), where nothing changes.
    """
    global _retained
    if _retained:
        return True
    if not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc":
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    # mallopt returns 1 on success
    _retained = bool(mallopt(_M_MMAP_MAX, 0)) and bool(mallopt(_M_TRIM_THRESHOLD, 2 ** 31 - 1))
    return _retained
