"""Networks small enough for quick tests (torch): one copy for every test module that needs one."""

from __future__ import annotations

TINY_MILLIPCD = dict(input_points=64, output_points=128, num_seeds=16, input_seeds=8, ratios=(2, 2, 2),
                     sa=((32, 0.5, 8, (16, 16)), (8, 1.0, 8, (32,))))


def tiny_millipcd(**kw):
    """A ``small``-preset MilliPCD of 64 points in, 128 out (``kw``: GlobalConfig fields over those)."""
    from millipcd.model import MilliPCD, preset

    return MilliPCD(preset("small", **{**TINY_MILLIPCD, **kw}))
