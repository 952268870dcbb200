"""Where the coarse points of the grid recording and of its simulated office sit, band by band.

The scene section of ``benchmarks/real_vs_sim.py`` compares one number, the frame-mode coarse points per
position; this splits it: both clouds (``millipcd.imaging.image_frames``, frame mode, the same positions) are
taken back into each point's own radar frame and counted per position in range bands (``--step`` m), in
azimuth bands (20 deg) and elevation bands (7.5 deg, the grid's step), with their median SNR per band.
Variants of the simulation (``--variants``, comma-separated; tokens of one variant joined by ``+``) say which
path kind makes the points: ``base`` (the default path set of ``simulate_grid``), ``specular`` / ``diffuse`` /
``through_wall`` (only that class, ``SimConfig.paths``), ``no_floor`` (the receiver's static floor off),
``no_floor_scatter`` (the diffuse paths ending on the room's floor dropped), ``fixed_scattering`` (the
world-fixed scatter points with their material's S at every incidence instead of the Rayleigh share of their
rms height along the ray, ``SimConfig.incidence_roughness``), ``depth_N`` (Sionna's max_depth N), ``vis_N``
(at most N world-fixed visible scatter points per keyframe instead of 600) and ``floor_sigma_X`` (the floor's
rms height X mm instead of its material's), ``sionna`` (the paths as Sionna traces them: its own single-bounce
diffuse paths, no world-fixed, hidden or through-wall scatter), ``no_chair_metal`` / ``no_chair`` (the office
chair in front without its metal parts, or without it). ``--lobe`` sets every
rough material's scattering lobe first (``calibrate_materials.py``'s ``office_with``). The per-chirp median
range power per band is printed beside the counts, and the scene statistics of ``benchmarks/real_vs_sim.py``
(its ``scene_stats``) of every variant against the real ones. Ends with one JSON line.

    .venv/bin/python benchmarks/grid_points.py [--positions 48] [--step 0.5] [--variants base,no_floor_scatter]
        [--lobe back:1:20:0.1]
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402
from real_vs_sim import depth_cloud, grid_subset, real_grid_capture, scene_rows, scene_stats  # noqa: E402

AZ_EDGES = np.arange(-60, 61, 20)
EL_EDGES = np.arange(-30, 31, 7.5)


def _floor_sigma(token: str) -> float | None:
    """X of a ``floor_sigma_X`` token [mm], else None."""
    try:
        return float(token[12:]) if token.startswith("floor_sigma_") else None
    except ValueError:
        return None


VARIANT_TOKENS = {"base", "sionna", "specular", "diffuse", "through_wall", "no_floor", "no_floor_scatter",
                  "fixed_scattering", "incidence_roughness", "no_chair_metal", "no_chair"}


def variant_room(tokens: set, room=None):
    """The grid office (``room``, default the built-in) with the scene and material tokens applied."""
    import scenes
    from scenes.room import Room

    room = room if room is not None else scenes.builtin("grid_scan_office")
    if "no_chair_metal" in tokens or "no_chair" in tokens:
        objects = [o for o in copy.deepcopy(room.objects) if not ("no_chair" in tokens and o.name == "chair")]
        for o in objects:
            if o.name == "chair":
                o.parts = [p for p in o.parts if p.material != "metal"]
        room = Room(room.name, room.floor_polygon, room.height, room.structure, objects, room.air, seed=None,
                    style=room.style)
    for t in tokens:
        if _floor_sigma(t) is not None:
            room = copy.deepcopy(room)
            floor = next(p.material for p in room.parts if str(p.object).startswith("floor"))   # floor0, floor1
            room.materials[floor] = dataclasses.replace(room.materials[floor], roughness_m=_floor_sigma(t) * 1e-3)
    return room


def simulate(radar, poses, variant: str, rays: int, every: int, room=None, stride: int = 1,
             path_counts: list | None = None) -> np.ndarray:
    """complex [F, L, T, R, N]: the grid office (``room``, default the built-in) at ``poses`` (the capture's
    frame) as ``simulate_grid`` does (``millipcd.workflows.real_grid.grid_blocks``, one trace per ``every``
    positions), with the variant's changes (tokens joined by ``+``, module docstring); every ``stride``-th
    position of a block only. ``path_counts``: a list that gets each keyframe's number of paths."""
    from millipcd.workflows.real_grid.simulate import grid_blocks
    from scenes.grid_office import room_T_radar
    from sim.fmcw import DIFFUSE
    from sim.raytrace import TraceOptions
    from sim.receiver import Receiver
    import sim.simulate as simulate_module
    from sim.simulate import SimConfig

    tokens = set(variant.split("+"))
    for t in tokens - VARIANT_TOKENS:
        if not (t.startswith(("depth_", "vis_")) and t.split("_")[1].isdigit()) and _floor_sigma(t) is None:
            raise ValueError(f"grid_points: unknown variant token {t!r}")
    room = variant_room(tokens, room)
    paths = next((t for t in tokens if t in ("specular", "diffuse", "through_wall")), "all")
    depth = next((int(t[6:]) for t in tokens if t.startswith("depth_")), 2)
    trace = TraceOptions(rays=rays, max_depth=depth)
    if "sionna" in tokens:      # the paths as Sionna traces them: its own diffuse, no hidden or through-wall
        config = SimConfig(trace=trace, diffuse="sionna", hidden=False, through_wall=False, paths=paths)
    else:
        config = SimConfig(trace=trace, paths=paths, incidence_roughness="fixed_scattering" not in tokens)
    kw = {"max_visible_points": int(t[4:]) for t in tokens if t.startswith("vis_")}
    original = simulate_module.keyframe_paths

    def without_floor_scatter(*args, **kwargs):
        """The keyframe's paths less the diffuse ones that end on the floor (z < 2 cm, room frame)."""
        p, n = original(*args, **kwargs)
        return p.select(~(((p.kind & DIFFUSE) > 0) & (p.last[:, 2] < 0.02))), n

    if "no_floor_scatter" in tokens:     # keyframe_blocks looks keyframe_paths up in its module
        simulate_module.keyframe_paths = without_floor_scatter
    out = []
    try:
        for _, p, _, adc in grid_blocks(room, radar, room_T_radar() @ poses, config,
                                        Receiver(floor="no_floor" not in tokens), every, stride, kw):
            out.append(adc)
            if path_counts is not None:
                path_counts.append(len(p))
    finally:
        simulate_module.keyframe_paths = original
    return np.concatenate(out)


def profile_bands(adc, range_bin: float, step: float) -> dict:
    """Per-chirp range power of ``adc`` complex [F, L, T, R, N], median over chirps, channels and frames, then
    its median bin in each ``step`` m band [dBFS] (and the median bin of the whole profile)."""
    from millipcd.imaging import adcstats

    p = np.abs(adcstats.range_spectrum(adc)) ** 2
    med = 10 * np.log10(np.maximum(np.median(p.reshape(-1, p.shape[-1]), 0), 1e-30))
    out = {f"{a:g}": round(float(np.median(med[int(a / range_bin): int((a + step) / range_bin)])), 1)
           for a in np.arange(0.25, 6.01 - step, step)}
    out["all"] = round(float(np.median(med)), 1)
    return out


def bands(cloud, poses, n_pos: int, step: float) -> dict:
    """Points per position and median SNR [dB] per range / azimuth / elevation band of ``cloud``."""
    f = np.asarray(cloud.attributes["frame"])
    T = np.asarray(poses)[f]
    local = np.einsum("nji,nj->ni", T[:, :3, :3], cloud.xyz - T[:, :3, 3])    # R^T (p - t)
    r = np.linalg.norm(local, axis=1)
    az = np.degrees(np.arctan2(local[:, 1], local[:, 0]))
    el = np.degrees(np.arctan2(local[:, 2], np.hypot(local[:, 0], local[:, 1])))
    snr = np.asarray(cloud.attributes["snr_db"], np.float64)
    out = {}
    for name, v, edges in (("range", r, np.arange(0.25, 6.01, step)), ("az", az, AZ_EDGES), ("el", el, EL_EDGES)):
        k = np.digitize(v, edges) - 1
        rows = {}
        for i in range(len(edges) - 1):
            m = k == i
            rows[f"{edges[i]:g}"] = (round(m.sum() / n_pos, 2), round(float(np.median(snr[m])), 1) if m.any() else None)
        rows["beyond"] = (round(float((k >= len(edges) - 1).sum()) / n_pos, 2), None)
        out[name] = rows
    out["total"] = round(len(r) / n_pos, 2)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--positions", type=int, default=48)
    ap.add_argument("--rays", type=int, default=20_000)
    ap.add_argument("--step", type=float, default=0.5)
    ap.add_argument("--variants", default="base,specular,diffuse,through_wall,no_floor")
    ap.add_argument("--lobe", default=None, help="every rough material's lobe, as calibrate_materials.py writes it "
                    "(e.g. back:1:20:0.1); default: the materials in force")
    args = ap.parse_args()
    from millipcd.capture import Capture
    from millipcd.imaging.pipeline import image_frames

    t0 = time.time()
    print("machine:", json.dumps(machine()))
    idx, every = grid_subset(args.positions)
    with tempfile.TemporaryDirectory(prefix="grid-points-") as tmp:
        with Capture(real_grid_capture(tmp)) as c:
            radar, poses, real = c.radar, np.asarray(c.world_T_radar)[idx], np.asarray(c.adc[idx.tolist()])
    rb = float(radar.range_bin)
    depth = depth_cloud()
    real_stats = scene_stats(real, poses, radar, depth)
    res = {"real": bands(image_frames(real, poses, radar, mode="frame", progress=False), poses, len(idx), args.step)}
    res["real"]["profile"] = profile_bands(real, rb, args.step)
    scene = {}
    room = None
    if args.lobe:
        from calibrate_materials import office_with, parse_lobe
        room = office_with(1.0, parse_lobe(args.lobe))
    for v in args.variants.split(","):
        x = simulate(radar, poses, v, args.rays, every, room)
        res[v] = bands(image_frames(x, poses, radar, mode="frame", progress=False), poses, len(idx), args.step)
        res[v]["profile"] = profile_bands(x, rb, args.step)
        scene[v] = scene_rows(real_stats, scene_stats(x, poses, radar, depth))
    names = list(res)
    print(f"\npoints per position (median SNR dB) per band, {len(idx)} positions; totals: "
          + ", ".join(f"{n} {res[n]['total']}" for n in names))
    for axis in ("range", "az", "el"):
        print(f"\n{axis:>8s} " + " ".join(f"{n:>16s}" for n in names))
        for b in res["real"][axis]:
            cells = []
            for n in names:
                c, s = res[n][axis][b]
                cells.append(f"{c:7.2f} ({s:5.1f})" if s is not None else f"{c:7.2f}        ")
            print(f"{b:>8s} " + " ".join(f"{x:>16s}" for x in cells))
    print("\nper-chirp median range power, median bin of each band [dBFS]")
    print(f"{'range':>8s} " + " ".join(f"{n:>16s}" for n in names))
    for b in res["real"]["profile"]:
        print(f"{b:>8s} " + " ".join(f"{res[n]['profile'][b]:16.1f}" for n in names))
    print("\nscene statistics of benchmarks/real_vs_sim.py: sim - real (* = outside target), met of 11")
    print(f"{'statistic':24s} {'real':>9s} " + " ".join(f"{n:>16s}" for n in scene))
    for k in real_stats:
        print(f"{k:24s} {real_stats[k]:9.2f} " + " ".join(
            f"{scene[n][k]['diff']:+15.2f}{' ' if scene[n][k]['met'] else '*'}" for n in scene))
    print(f"{'met':24s} {'':9s} " + " ".join(f"{sum(r['met'] for r in scene[n].values()):16d}" for n in scene))
    print(json.dumps({"positions": int(len(idx)), "bands": res, "scene": scene, "wall_s": round(time.time() - t0, 1)}))


if __name__ == "__main__":
    main()
