"""The grid scan's office (``scenes.builtin("grid_scan_office")``) simulated with parts of the scene, the
tracer or the receiver changed: which of them sets the receiver statistics that miss the real recording.

``millipcd.workflows.real_grid.simulate_grid`` traces one keyframe per 16 positions (the middle one) and
synthesises every position from its paths; this runs the same loop (``grid_blocks``, through
``grid_points.simulate``, the same seeds) for ``--per`` positions of each block of 16 (4: 48 of the 192), in
memory, at the real capture's poses (``--capture``, the ``scan.capture.h5`` that ``examples/real_grid_scan.sh``
writes). Variants (``--variants``, comma-separated; each is a set of ``grid_points.py`` tokens):

- ``base``: 20000 rays, depth 2, the paths as Sionna traces them (its own diffuse; ``sionna``), the default
  receiver;
- ``no_floor``: the receiver's static floor off (what the scene alone gives);
- ``no_chair_metal``, ``no_chair``: the office chair in front without its metal parts, or without it;
- ``depth_N``: the tracer's ``max_depth`` N, receiver floor off;
- ``fixed``: the training simulator's path set (``SimConfig`` defaults: world-fixed diffuse points of
  ``sim.hidden`` instead of Sionna's single-bounce diffuse paths, plus hidden scatter and through-wall image
  returns), the path set ``simulate_grid`` (``hw grid-scan``) simulates (``grid_points.py``'s ``base``).

Prints, per variant, the ``adcstats`` statistics (median over frames), the per-chirp peak's level and place,
the paths of the first keyframe and the run's wall time; ends with one JSON line.

    .venv/bin/python benchmarks/grid_variants.py --capture OUT/scan.capture.h5 [--variants base,no_floor]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402

DEFAULT = "base,no_floor,no_chair_metal,no_chair,depth_4,fixed"
STATS = ("static_floor_dbfs", "peak_median_chirp_db", "peak_median_coherent_db", "noise_floor_dbfs",
         "image_db", "peaks_over_12db")


def tokens(variant: str) -> str:
    """The ``grid_points.simulate`` tokens of a variant of this benchmark (module docstring)."""
    if "scatter_x" in variant:
        raise ValueError(f"grid_variants: {variant!r} is gone: materials are rms heights now (scenes.materials); "
                         "grid_points.py has floor_sigma_X and --lobe")
    if variant == "fixed":
        return "base"
    if variant.startswith("depth_"):
        return f"sionna+{variant}+no_floor"
    if variant in ("base", "no_floor", "no_chair_metal", "no_chair"):
        return "sionna" if variant == "base" else f"sionna+{variant}"
    raise ValueError(f"grid_variants: unknown variant {variant!r}")


def run(variant, radar, poses, per: int, rays: int) -> dict:
    """``variant`` simulated at ``per`` of each 16 of ``poses`` (the capture's frame): its statistics."""
    from grid_points import simulate

    from millipcd.imaging import adcstats

    counts = []
    t0 = time.time()
    x = simulate(radar, poses, tokens(variant), rays, 16, stride=16 // per, path_counts=counts)
    wall = time.time() - t0
    st = [adcstats.all_stats(f) for f in x]
    per_chirp = (np.abs(adcstats.range_spectrum(x)) ** 2).reshape(-1, x.shape[-1])
    top = np.bincount(per_chirp.argmax(-1), minlength=x.shape[-1])
    k = int(np.argmax(top))
    return {"stats": {s: float(np.median([d[s] for d in st])) for s in STATS},
            "peak_dbfs": float(np.median(10 * np.log10(per_chirp.max(-1)))),
            "peak_at_m": round(k * radar.range_bin, 2), "peak_share": round(float(top[k] / top.sum()), 2),
            "paths_first_key": counts[0], "frames": len(x), "wall_s": round(wall, 1)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--capture", required=True, help="the real grid's scan.capture.h5 (its poses and radar)")
    ap.add_argument("--variants", default=DEFAULT)
    ap.add_argument("--per", type=int, default=4, help="positions synthesised per block of 16")
    ap.add_argument("--rays", type=int, default=20_000)
    args = ap.parse_args()
    from millipcd.capture import Capture

    print("machine:", json.dumps(machine()))
    with Capture(args.capture) as c:
        radar, poses = c.radar, c.world_T_radar.copy()
    res = {}
    print(f"{'variant':18s} {'floor':>7s} {'p/m':>6s} {'p/m coh':>7s} {'peak':>7s} {'at m':>5s} {'share':>5s} "
          f"{'paths':>6s} {'wall s':>6s}")
    for v in args.variants.split(","):
        r = res[v] = run(v, radar, poses, args.per, args.rays)
        s = r["stats"]
        print(f"{v:18s} {s['static_floor_dbfs']:7.1f} {s['peak_median_chirp_db']:6.1f} "
              f"{s['peak_median_coherent_db']:7.1f} {r['peak_dbfs']:7.1f} {r['peak_at_m']:5.2f} {r['peak_share']:5.2f} "
              f"{r['paths_first_key']:6d} {r['wall_s']:6.1f}")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
