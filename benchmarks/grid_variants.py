"""The grid scan's office (``scenes.builtin("grid_scan_office")``) simulated with parts of the scene, the
materials, the tracer or the receiver changed: which of them sets the statistics that miss the real recording.

``millipcd.workflows.real_grid.simulate_grid`` traces one keyframe per 16 positions (the middle one) and
synthesises every position from its paths; this runs the same loop (``sim.simulate.keyframe_blocks``, the same
seeds) for ``--per`` positions of each block of 16 (4: 48 of the 192), in memory, at the real capture's poses
(``--capture``, the ``scan.capture.h5`` that ``examples/real_grid_scan.sh`` writes). Variants (``--variants``,
comma-separated):

- ``base``: 20000 rays, depth 2, Sionna's diffuse, the default receiver;
- ``no_floor``: the receiver's static floor off (what the scene alone gives);
- ``no_chair_metal``, ``no_chair``: the office chair in front without its metal parts, or without it;
- ``scatter_xK``: every material's scattering coefficient times K (at most 1);
- ``depth_N``: the tracer's ``max_depth`` N, receiver floor off;
- ``fixed``: the training simulator's path set (``SimConfig.diffuse = "fixed"``: world-fixed diffuse
  points of ``sim.hidden`` instead of Sionna's single-bounce diffuse paths, plus hidden scatter and
  through-wall image returns), the path set ``simulate_grid`` (``hw grid-scan``) simulates: at ``--per 16``,
  the same rays and the room read from the folder that grid-scan saves, its frames are that ``sim.capture.h5``'s
  bit for bit (the room built in memory, as here, gives samples 0.8 % apart on the 3 x 16 grid at 5000 rays);
  ``fixed_scatter_xK``: that with the coefficients times K.

Prints, per variant, the ``adcstats`` statistics (median over frames), the per-chirp peak's level and place,
the paths of the first keyframe and the run's wall time; ends with one JSON line.

    .venv/bin/python benchmarks/grid_variants.py --capture OUT/scan.capture.h5 [--variants base,no_floor]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402

DEFAULT = "base,no_floor,no_chair_metal,no_chair,scatter_x2,scatter_x3,depth_4,fixed,fixed_scatter_x2"
STATS = ("static_floor_dbfs", "peak_median_chirp_db", "peak_median_coherent_db", "noise_floor_dbfs",
         "image_db", "peaks_over_12db")


def office(variant: str):
    """The grid office with the variant's scene and material changes."""
    import scenes
    from scenes.room import Room

    room = scenes.builtin("grid_scan_office")
    objects = room.objects
    if variant.endswith("no_chair_metal"):
        for o in objects:
            if o.name == "chair":
                o.parts = [p for p in o.parts if p.material != "metal"]
    elif variant.endswith("no_chair"):
        objects = [o for o in objects if o.name != "chair"]
    out = Room(room.name, room.floor_polygon, room.height, room.structure, objects, room.air, seed=None,
               style=room.style)
    if "scatter_x" in variant:
        k = float(variant.split("scatter_x")[1])
        for g, m in out.materials.items():
            out.materials[g] = dataclasses.replace(m, scattering_coefficient=min(1.0, k * m.scattering_coefficient))
    return out


def run(variant, radar, room_poses, per: int, rays: int) -> dict:
    from sim.fmcw import FrontEnd, Synthesizer
    from sim.hidden import HiddenScatterers
    from sim.raytrace import RoomTracer, TraceOptions
    from sim.receiver import Receiver, noise_rms_for
    from sim.simulate import SimConfig, keyframe_blocks
    from millipcd.imaging import adcstats

    depth = int(variant.split("depth_")[1]) if variant.startswith("depth_") else 2
    floor = not (variant == "no_floor" or variant.startswith("depth_"))
    fixed = variant.startswith("fixed")
    room = office(variant)
    # the training simulator's path set (SimConfig() defaults) or, without it, the paths as Sionna traces them
    config = SimConfig(trace=TraceOptions(rays=rays, max_depth=depth)) if fixed else SimConfig(
        trace=TraceOptions(rays=rays, max_depth=depth), diffuse="sionna", hidden=False, through_wall=False)
    tracer = RoomTracer(room, radar.center_frequency, config.trace)
    hidden = HiddenScatterers(room, tracer, spacing=config.hidden_spacing, seed=config.seed) if fixed else None
    syn = Synthesizer(radar, FrontEnd(adc_noise_rms=noise_rms_for(radar.sample_rate), receiver=Receiver(floor=floor)))
    frames, n_paths = [], []
    t0 = time.time()
    for _, paths, _, adc in keyframe_blocks(tracer, hidden, syn, room_poses, config, 16, stride=16 // per):
        n_paths.append(len(paths))
        frames.append(adc)
    wall = time.time() - t0
    x = np.concatenate(frames)
    st = [adcstats.all_stats(f) for f in x]
    per_chirp = (np.abs(adcstats.range_spectrum(x)) ** 2).reshape(-1, x.shape[-1])
    top = np.bincount(per_chirp.argmax(-1), minlength=x.shape[-1])
    k = int(np.argmax(top))
    return {"stats": {s: float(np.median([d[s] for d in st])) for s in STATS},
            "peak_dbfs": float(np.median(10 * np.log10(per_chirp.max(-1)))),
            "peak_at_m": round(k * radar.range_bin, 2), "peak_share": round(float(top[k] / top.sum()), 2),
            "paths_first_key": n_paths[0], "frames": len(x), "wall_s": round(wall, 1)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--capture", required=True, help="the real grid's scan.capture.h5 (its poses and radar)")
    ap.add_argument("--variants", default=DEFAULT)
    ap.add_argument("--per", type=int, default=4, help="positions synthesised per block of 16")
    ap.add_argument("--rays", type=int, default=20_000)
    args = ap.parse_args()
    from millipcd.capture import Capture
    from scenes.grid_office import room_T_radar

    print("machine:", json.dumps(machine()))
    with Capture(args.capture) as c:
        radar, poses = c.radar, c.world_T_radar.copy()
    room_poses = room_T_radar() @ poses
    res = {}
    print(f"{'variant':18s} {'floor':>7s} {'p/m':>6s} {'p/m coh':>7s} {'peak':>7s} {'at m':>5s} {'share':>5s} "
          f"{'paths':>6s} {'wall s':>6s}")
    for v in args.variants.split(","):
        r = res[v] = run(v, radar, room_poses, args.per, args.rays)
        s = r["stats"]
        print(f"{v:18s} {s['static_floor_dbfs']:7.1f} {s['peak_median_chirp_db']:6.1f} "
              f"{s['peak_median_coherent_db']:7.1f} {r['peak_dbfs']:7.1f} {r['peak_at_m']:5.2f} {r['peak_share']:5.2f} "
              f"{r['paths_first_key']:6d} {r['wall_s']:6.1f}")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
