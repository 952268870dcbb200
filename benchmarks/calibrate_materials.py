"""Calibration of what the literature leaves open in ``scenes/materials.py``, on the grid recording.

Two global parameters, the same for every material group and every room (no per-room tuning):

- the roughness scale k: a common factor on every group's rms height ``ROUGHNESS_M`` (each group's
  scattering coefficient then follows from the Rayleigh factor, ``scattering_from_roughness``);
- the scattering lobe of the rough materials: Lambertian, or Degli-Esposti's backscattering lobe
  (``BackscatteringPattern(alpha_r, alpha_i, lambda_)``), written ``back:ALPHA_R:ALPHA_I:LAMBDA``.

For each candidate the built-in ``grid_scan_office`` with those materials is simulated at ``--positions``
of the recording's 192 poses exactly as the scene section of ``benchmarks/real_vs_sim.py`` does (that
module's functions: ``simulate_grid`` of ``millipcd hw grid-scan``, 2e4 rays, one trace per 16 positions),
and its scene statistics are compared with the real ones at the same positions. Residual of a statistic:
its difference over its target (3 dB for levels, 6 dB for peaks over the median, 25 % of the real value for
the cloud figures); the cost is the mean squared residual over all of them. Prints the residuals of every
candidate and the chosen one (the least cost), and ends with one JSON line. The chosen values are then
written into ``scenes/materials.py`` (``ROUGHNESS_SCALE``, ``LOBE``) by hand; k is relative to the
``ROUGHNESS_SCALE`` in force, so a rerun after that should choose k = 1.

    .venv/bin/python benchmarks/calibrate_materials.py [--positions 48] [--scales 1,2,3] \
        [--lobes lambertian,back:1:4:0.5]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402


def parse_lobe(text: str) -> tuple:
    """``lambertian`` | ``back:ALPHA_R:ALPHA_I:LAMBDA`` -> (pattern, alpha_r, alpha_i, lambda_)."""
    if text == "lambertian":
        return ("lambertian", 1, 1, 1.0)
    kind, a_r, a_i, lam = text.split(":")
    if kind != "back":
        raise ValueError(f"lobe {text!r}: expected 'lambertian' or 'back:ALPHA_R:ALPHA_I:LAMBDA'")
    return ("backscattering", int(a_r), int(a_i), float(lam))


def office_with(scale: float, lobe: tuple):
    """The grid office with every group's rms height times ``scale`` (relative to the materials in force)
    and the scattering ``lobe``."""
    import scenes
    from scenes.materials import ROUGHNESS_M, ROUGHNESS_SCALE, build_materials

    room = scenes.builtin("grid_scan_office")
    mats = build_materials(ROUGHNESS_SCALE * scale, lobe)
    for g, m in room.materials.items():
        if g in ROUGHNESS_M:
            room.materials[g] = mats[g]
        elif m.roughness_m is not None:       # groups defined outside ROUGHNESS_M keep their own heights
            room.materials[g] = dataclasses.replace(m, roughness_m=m.roughness_m * scale, pattern=lobe[0],
                                                    alpha_r=lobe[1], alpha_i=lobe[2], lambda_=lobe[3])
    return room


def residuals(rows: dict) -> dict:
    """Difference over target of every scene statistic (``real_vs_sim.scene_rows``)."""
    from real_vs_sim import SCENE_DB, SCENE_OVER

    out = {}
    for k, r in rows.items():
        tol = 3.0 if k in SCENE_DB else 6.0 if k in SCENE_OVER else 0.25 * abs(r["real"])
        out[k] = r["diff"] / tol
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--positions", type=int, default=48)
    ap.add_argument("--rays", type=int, default=20_000)
    ap.add_argument("--scales", default="0.5,1,2,3", help="roughness scales k to try (comma-separated)")
    ap.add_argument("--lobes", default="lambertian,back:1:2:0.5,back:1:6:0.5",
                    help="lobes to try: lambertian | back:ALPHA_R:ALPHA_I:LAMBDA (comma-separated)")
    args = ap.parse_args()
    from millipcd.capture import Capture
    from real_vs_sim import depth_cloud, grid_subset, real_grid_capture, scene_rows, scene_stats, simulate_office

    t0 = time.time()
    print("machine:", json.dumps(machine()))
    idx, every = grid_subset(args.positions)
    candidates = [(float(k), parse_lobe(lobe)) for lobe in args.lobes.split(",") for k in args.scales.split(",")]
    results = []
    with tempfile.TemporaryDirectory(prefix="calibrate-materials-") as tmp:
        with Capture(real_grid_capture(tmp)) as c:
            radar, poses, adc = c.radar, np.asarray(c.world_T_radar)[idx], np.asarray(c.adc[idx.tolist()])
        depth = depth_cloud()
        real = scene_stats(adc, poses, radar, depth)
        for k, lobe in candidates:
            t1 = time.time()
            sim = scene_stats(simulate_office(radar, poses, tmp, office_with(k, lobe), args.rays, every),
                              poses, radar, depth)
            rows = scene_rows(real, sim)
            res = residuals(rows)
            cost = float(np.mean(np.square(list(res.values()))))
            results.append({"scale": k, "lobe": list(lobe), "cost": round(cost, 3),
                            "met": sum(r["met"] for r in rows.values()),
                            "residuals": {s: round(v, 2) for s, v in res.items()}, "rows": rows,
                            "wall_s": round(time.time() - t1, 1)})
            print(f"k {k:4.2f} lobe {':'.join(map(str, lobe)):24s} cost {cost:7.2f} met {results[-1]['met']:2d}/"
                  f"{len(rows)}  " + " ".join(f"{s.split('_db')[0]}={v:+.1f}" for s, v in res.items()), flush=True)
    best = min(results, key=lambda r: r["cost"])
    from real_vs_sim import print_scene_table
    from scenes.materials import ROUGHNESS_SCALE

    print(f"\nchosen: roughness scale k = {best['scale']} (ROUGHNESS_SCALE = {ROUGHNESS_SCALE * best['scale']:g}), "
          f"lobe {tuple(best['lobe'])}, cost {best['cost']}, {len(idx)} positions, {args.rays} rays")
    print_scene_table(best["rows"])
    print(json.dumps({"positions": len(idx), "rays": args.rays, "roughness_scale_in_force": ROUGHNESS_SCALE,
                      "chosen": {"scale": best["scale"], "roughness_scale": ROUGHNESS_SCALE * best["scale"],
                                 "lobe": best["lobe"], "cost": best["cost"]},
                      "candidates": [{k: v for k, v in r.items() if k != "rows"} for r in results],
                      "real": {k: r["real"] for k, r in best["rows"].items()}, "wall_s": round(time.time() - t0, 1)}))


if __name__ == "__main__":
    main()
