"""argparse ``type=`` callables that check: a zero, negative or out-of-range number is an error naming
the option (argparse adds it: ``argument --fps: must be > 0, got '0'``), never a silent default."""

from __future__ import annotations

import argparse
import math


def _number(kind, lo=None, hi=None, lo_open=False, hi_open=False):
    word = "an integer" if kind is int else "a number"

    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {word}, got {text!r}") from None
        if kind is float and not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise argparse.ArgumentTypeError(f"must be {'>' if lo_open else '>='} {lo:g}, got {text!r}")
        if hi is not None and (v >= hi if hi_open else v > hi):
            raise argparse.ArgumentTypeError(f"must be {'<' if hi_open else '<='} {hi:g}, got {text!r}")
        return v

    parse.__name__ = f"{kind.__name__}_in_range"  # argparse names the type in "invalid ... value" messages
    parse.hi = hi   # the help of a generated option says "at most" (millipcd.cli.config_options)
    return parse


positive_int = _number(int, 1)                   # >= 1
nonneg_int = _number(int, 0)                     # >= 0
positive_float = _number(float, 0, lo_open=True)  # > 0
nonneg_float = _number(float, 0)                 # >= 0
finite_float = _number(float)                    # any finite number
fraction = _number(float, 0, 1)                  # [0, 1]
open_fraction = _number(float, 0, 1, lo_open=True, hi_open=True)   # (0, 1)


def int_in(lo: int, hi: int | None = None):
    """An integer in [lo, hi]."""
    return _number(int, lo, hi)


def float_in(lo: float, hi: float | None = None, lo_open: bool = False):
    return _number(float, lo, hi, lo_open=lo_open)


def frame_slice(text: str) -> str:
    """``A:B`` with integers, either may be empty or negative (Python slice): checked, returned as given."""
    parts = text.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected A:B (Python slice of frame indices), got {text!r}")
    for part in parts:
        if part.strip():
            try:
                int(part)
            except ValueError:
                raise argparse.ArgumentTypeError(f"expected A:B with integers, got {text!r}") from None
    return text


def ratio(n: int):
    """``8:1:1``-style counts (``n`` of them, integers >= 0, not all zero) -> tuple of ints."""
    def parse(text: str) -> tuple[int, ...]:
        parts = text.split(":")
        try:
            counts = tuple(int(x) for x in parts)
        except ValueError:
            counts = ()
        if len(counts) != n or min(counts) < 0 or sum(counts) == 0:
            example = ":".join(["8", "1", "1"][:n]) if n == 3 else ":".join(["1"] * n)
            raise argparse.ArgumentTypeError(f"expected {n} counts >= 0 such as {example}, got {text!r}")
        return counts

    parse.__name__ = "ratio"
    parse.show = lambda counts: ":".join(map(str, counts))   # a default in the help, as it is typed
    return parse


# --- torch devices -----------------------------------------------------------------------------------------

CUDA_WHEELS = "https://pytorch.org/get-started/locally/"   # the pip command of each CUDA build of torch


def torch_device(text: str) -> str:
    """``--device``: ``cpu`` (torch is not imported), or a device this torch can use (``cuda``, ``cuda:1``,
    ``mps``), checked once when the command line is read; anything else is an error naming the device and
    what to install or check."""
    if text == "cpu":
        return text
    import torch

    try:
        dev = torch.device(text)
    except RuntimeError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a torch device (cpu, cuda, cuda:N or mps)") from None
    if dev.type == "cuda":
        if torch.version.cuda is None:
            raise argparse.ArgumentTypeError(
                f"{text}: this torch {torch.__version__} is a CPU-only build; for a GPU install a CUDA build of torch "
                f"({CUDA_WHEELS} gives the pip command for your CUDA version) or use --device cpu")
        n = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if n == 0:
            raise argparse.ArgumentTypeError(f"{text}: torch {torch.__version__} (CUDA {torch.version.cuda}) sees no "
                                             "CUDA GPU (check nvidia-smi and CUDA_VISIBLE_DEVICES) or use --device cpu")
        if dev.index is not None and dev.index >= n:
            names = "cuda:0" if n == 1 else f"cuda:0..cuda:{n - 1}"
            raise argparse.ArgumentTypeError(f"{text}: there {'is' if n == 1 else 'are'} only {n} CUDA "
                                             f"device{'s' if n != 1 else ''} ({names})")
    elif dev.type == "mps" and not torch.backends.mps.is_available():
        raise argparse.ArgumentTypeError(f"{text}: this torch {torch.__version__} has no usable MPS (Apple GPU) "
                                         "backend")
    elif dev.type not in ("cuda", "mps", "cpu"):
        raise argparse.ArgumentTypeError(f"{text}: device type {dev.type!r} is not supported "
                                         "(cpu, cuda, cuda:N or mps)")
    return text
