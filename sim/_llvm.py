"""Point Dr.Jit at a working libLLVM before mitsuba/drjit are imported (imported first by sim/__init__).

Dr.Jit's LLVM backend (how Sionna RT runs without a GPU) crashes on LLVM 14/15 ("Cannot select:
fmaximum"), which are what Debian ships by default; it needs libLLVM >= 17. If ``DRJIT_LIBLLVM_PATH`` is
unset we look for the newest libLLVM >= 17 in the usual places and set it; if there is none we raise a
one-line error naming the Debian package to install. A machine with a CUDA GPU does not need LLVM at all.
"""

from __future__ import annotations

import glob
import os
import re

MIN_LLVM = 17
SEARCH_GLOBS = (
    "/usr/lib/x86_64-linux-gnu/libLLVM-*.so*", "/usr/lib/x86_64-linux-gnu/libLLVM.so.*",
    "/usr/lib/aarch64-linux-gnu/libLLVM-*.so*", "/usr/lib/aarch64-linux-gnu/libLLVM.so.*",
    "/usr/lib/llvm-*/lib/libLLVM*.so*", "/usr/local/lib/libLLVM*.so*", "/opt/homebrew/opt/llvm/lib/libLLVM*.dylib",
)


def _major(path: str) -> int | None:
    """LLVM major version from a library file name (libLLVM-19.so, libLLVM.so.19.1, llvm-19/lib/libLLVM.so)."""
    m = (re.search(r"libLLVM-(\d+)", path) or re.search(r"libLLVM\.so\.(\d+)", path)
         or re.search(r"llvm-(\d+)/", path))
    return int(m.group(1)) if m else None


def find_libllvm(min_major: int = MIN_LLVM) -> str | None:
    """Path of the newest libLLVM with major version >= ``min_major`` on this system, or None."""
    found = []
    for pattern in SEARCH_GLOBS:
        for p in glob.glob(pattern):
            v = _major(p)
            if v is not None and v >= min_major and os.path.isfile(p):
                found.append((v, len(p), p))
    return max(found)[2] if found else None


def have_cuda_gpu() -> bool:
    """True when an NVIDIA driver is visible (then the CUDA variant is used and LLVM is not needed)."""
    return os.path.exists("/dev/nvidia0") or bool(glob.glob("/usr/lib/x86_64-linux-gnu/libcuda.so*"))


def ensure_libllvm() -> str | None:
    """Set ``DRJIT_LIBLLVM_PATH`` if unset; return it. Raises RuntimeError when no usable libLLVM exists."""
    current = os.environ.get("DRJIT_LIBLLVM_PATH")
    if current:
        return current
    path = find_libllvm()
    if path is None:
        if have_cuda_gpu():
            return None
        from millipcd.errors import SetupError

        raise SetupError(f"sim: Dr.Jit's LLVM backend needs libLLVM >= {MIN_LLVM} and none was found "
                         "(install it with `apt-get install libllvm19`, or set DRJIT_LIBLLVM_PATH)")
    os.environ["DRJIT_LIBLLVM_PATH"] = path
    return path


LIBLLVM_PATH = ensure_libllvm()
