"""Where the simulator runs: Mitsuba's CUDA variant and torch's CUDA device when there is a GPU, else the CPU.

``MILLIPCD_SIM_DEVICE`` overrides the choice: ``cpu`` (LLVM variant, torch on the CPU, e.g. to compare
against a GPU run), ``cuda`` (fail if there is no GPU) or unset / ``auto``. The variant must be set before
``sionna.rt`` is imported (Sionna keeps one that is already set), which ``sim.raytrace`` does through
``set_mitsuba_variant``. Results agree across devices to float32 rounding of the synthesis and of Dr.Jit's
sums (``benchmarks/gpu_check.sh`` compares them); thermal noise is drawn on the CPU on every device.
"""

from __future__ import annotations

import os

CUDA_VARIANT, LLVM_VARIANT = "cuda_ad_mono_polarized", "llvm_ad_mono_polarized"


def requested() -> str:
    """``MILLIPCD_SIM_DEVICE``: "auto" (default), "cpu" or "cuda"; anything else is a one-line error."""
    want = os.environ.get("MILLIPCD_SIM_DEVICE", "auto").strip().lower() or "auto"
    if want not in ("auto", "cpu", "cuda"):
        raise ValueError(f"MILLIPCD_SIM_DEVICE must be auto, cpu or cuda (got {want!r})")
    return want


def cuda_available() -> bool:
    """True when torch sees a CUDA device (then Dr.Jit's CUDA backend has a driver too)."""
    import torch

    return torch.cuda.is_available()


def choose(want: str, have_cuda: bool) -> str:
    """"cuda" or "cpu" for a request ("auto", "cpu", "cuda") on a machine with or without a GPU."""
    if want == "cuda" and not have_cuda:
        raise RuntimeError("MILLIPCD_SIM_DEVICE=cuda but torch sees no CUDA device")
    return "cuda" if want != "cpu" and have_cuda else "cpu"


def sim_device() -> str:
    """"cuda" or "cpu": where this process simulates."""
    return choose(requested(), cuda_available())


def torch_device():
    """torch.device of the synthesis (``sim.fmcw.Synthesizer``)."""
    import torch

    return torch.device(sim_device())


def set_mitsuba_variant() -> str:
    """Set Mitsuba's variant for ``sim_device()`` unless one is set already; return the variant in use."""
    import mitsuba as mi

    if mi.variant() is None:
        mi.set_variant(CUDA_VARIANT if sim_device() == "cuda" else LLVM_VARIANT)
    return mi.variant()
