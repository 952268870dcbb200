"""Simulator speed and convergence on a built-in room (``small_office``); the default physics against a
baseline.

Prints, for this machine: seconds per ray-traced pose and paths per pose at 2e4 / 1e5 / 2e5 rays (depth 2)
and at depth 3; the returned power against rays (convergence of the diffuse part) and the share of power a
third bounce adds; synthesis time per frame; end-to-end frames/s of ``simulate`` with default settings
(one trace per 10 frames) and with 10x more rays, in wall time and in CPU time (the machine may be
shared); keyframe carry against tracing every frame; the cost of the through-wall image returns and of the
world-fixed diffuse scatter; and end to end "before" (the baseline physics: Sionna's per-trace diffuse, no
through-wall image returns, no receiver model) against the default, on the small office and on
``cabinet_behind_drywall`` scanned facing its east wall. Ends with one JSON line of the figures.

    .venv/bin/python benchmarks/bench_sim.py [--seconds 3] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np


def machine() -> dict:
    import torch

    import sim  # noqa: F401
    import mitsuba as mi
    import sionna.rt  # noqa: F401  (sets the variant)

    return {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version(),
            "torch_threads": torch.get_num_threads(), "mitsuba_variant": mi.variant(),
            "libllvm": os.environ.get("DRJIT_LIBLLVM_PATH"), "load_avg_1min": os.getloadavg()[0]}


def trace_figures(room, radar, poses, rays, depth, repeats):
    from sim.fmcw import PATH_STATS_COLUMNS
    from sim.raytrace import RoomTracer, TraceOptions

    tracer = RoomTracer(room, radar.center_frequency, TraceOptions(rays=rays, max_depth=depth))
    tracer.trace(poses[0][:3, 3], seed=0)  # compile
    times, counts, power, diffuse = [], [], [], []
    for i in range(repeats):
        p = poses[i % len(poses)][:3, 3]
        t0 = time.perf_counter()
        paths = tracer.trace(p, seed=i)
        times.append(time.perf_counter() - t0)
        st = paths.stats()
        counts.append(len(paths))
        power.append(float(st["path_power"][PATH_STATS_COLUMNS.index("total")]))
        diffuse.append(float(st["path_power"][PATH_STATS_COLUMNS.index("diffuse")]))
    return {"s_per_pose": float(np.median(times)), "paths": float(np.mean(counts)),
            "power": float(np.mean(power)), "diffuse_power": float(np.mean(diffuse))}


def no_other_tracer() -> int:
    """Free the tracers of the sections before (a live scene slows every other scene's traces ~2x,
    ``sim.raytrace.SlowTraceWarning``) and return how many are still alive (0 expected)."""
    import gc

    from sim import raytrace

    gc.collect()
    return len(raytrace._LIVE)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=3.0, help="simulated scan length for the end-to-end figure")
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    args = ap.parse_args()
    import torch

    import scenes
    from sim.fmcw import ReturnPaths, Synthesizer
    from sim.hidden import HiddenScatterers
    from scenes import load as load_room
    from sim.simulate import SimConfig, radar_for, simulate
    from sim.raytrace import TraceOptions
    from sim.trajectory import handheld_trajectory

    torch.set_num_threads(1)
    info = machine()
    print("machine:", json.dumps(info))
    tmp = Path(tempfile.mkdtemp(prefix="bench_sim_"))
    room_dir = tmp / "small_office"
    scenes.builtin("small_office").save(room_dir, preview=False)
    room = load_room(room_dir)
    cfg = SimConfig()
    radar = radar_for(cfg)
    poses = handheld_trajectory(room, 4.0, 5.0, seed=0).world_T_radar
    reps = 4 if args.quick else 8
    torch.set_num_threads(1)

    figures = {"machine": info}
    for rays, depth in ((20_000, 2), (100_000, 2), (200_000, 2), (100_000, 3)):
        assert no_other_tracer() == 0, "a tracer of an earlier section is still alive"
        f = trace_figures(room, radar, poses, rays, depth, reps)
        figures[f"trace_{rays // 1000}k_d{depth}"] = f
        print(f"trace {rays:>7} rays depth {depth}: {f['s_per_pose'] * 1e3:7.1f} ms/pose, {f['paths']:6.0f} paths, "
              f"power {f['power']:.3e} (diffuse {f['diffuse_power']:.3e})")
    ref = figures["trace_200k_d2"]
    for k in ("trace_20k_d2", "trace_100k_d2"):
        figures[k]["diffuse_power_vs_200k"] = figures[k]["diffuse_power"] / ref["diffuse_power"]
    figures["depth3_extra_power_share"] = (figures["trace_100k_d3"]["power"] - figures["trace_100k_d2"]["power"]) \
        / figures["trace_100k_d3"]["power"]
    print(f"convergence: diffuse power at 2e4 / 1e5 rays = {figures['trace_20k_d2']['diffuse_power_vs_200k']:.2f} / "
          f"{figures['trace_100k_d2']['diffuse_power_vs_200k']:.2f} of 2e5; a third bounce adds "
          f"{100 * figures['depth3_extra_power_share']:.1f} % of the power")

    from sim.raytrace import RoomTracer

    assert no_other_tracer() == 0, "a tracer of an earlier section is still alive"
    tracer = RoomTracer(room, radar.center_frequency, TraceOptions(rays=20_000, max_depth=2))
    hidden = HiddenScatterers(room, tracer, spacing=cfg.hidden_spacing, incidence_roughness=cfg.incidence_roughness)
    t0 = time.perf_counter()
    hp = [hidden.paths(T) for T in poses[:reps]]
    figures["hidden_s_per_pose"] = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    fixed = [hidden.paths(T, include_visible=True) for T in poses[:reps]]
    figures["fixed_diffuse_s_per_pose"] = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    images = [hidden.image_paths(T) for T in poses[:reps]]
    figures["image_returns_s_per_pose"] = (time.perf_counter() - t0) / reps
    figures["image_returns_per_pose"] = float(np.mean([len(p) for p in images]))
    figures["fixed_diffuse_paths_per_pose"] = float(np.mean([len(p) for p in fixed]))
    print(f"world-fixed diffuse (visible + hidden): {figures['fixed_diffuse_s_per_pose'] * 1e3:.1f} ms/pose, "
          f"{figures['fixed_diffuse_paths_per_pose']:.0f} paths; through-wall image returns: "
          f"{figures['image_returns_s_per_pose'] * 1e3:.1f} ms/pose, {figures['image_returns_per_pose']:.1f} paths")
    syn = Synthesizer(radar)
    paths = ReturnPaths.concat([tracer.trace(poses[0][:3, 3]), hp[0]], poses[0][:3, 3])
    syn.frame(paths, poses[0])
    t0 = time.perf_counter()
    for i in range(reps * 3):
        syn.frame(paths, poses[0], velocity=(0.5, 0, 0))
    figures["synth_s_per_frame"] = (time.perf_counter() - t0) / (reps * 3)
    figures["synth_paths"] = len(paths)
    from millipcd.testing.reference_fmcw import reference_clean_frame   # the first implementation, same model
    t0 = time.perf_counter()
    for i in range(reps * 3):
        syn.to_adc(reference_clean_frame(syn, paths, poses[0], velocity=(0.5, 0, 0)))
    figures["synth_reference_s_per_frame"] = (time.perf_counter() - t0) / (reps * 3)
    print(f"synthesis, reference implementation (millipcd.testing.reference_fmcw): "
          f"{figures['synth_reference_s_per_frame'] * 1e3:.1f} ms/frame")
    print(f"hidden scatter: {figures['hidden_s_per_pose'] * 1e3:.1f} ms/pose; synthesis ({len(paths)} paths, "
          f"{radar.num_loops} loops): {figures['synth_s_per_frame'] * 1e3:.1f} ms/frame")

    # keyframe carry against tracing every frame: specular paths (deterministic geometry) carried from a
    # keyframe to the frames k = 1..10 frames away, compared with paths traced at those frames' own poses
    del hidden, tracer
    assert no_other_tracer() == 0, "a tracer of an earlier section is still alive"
    spec = RoomTracer(room, radar.center_frequency, TraceOptions(diffuse=False))
    walk = handheld_trajectory(room, 2.0, 50.0, seed=1)
    key = 40
    carried_paths = spec.trace(walk.world_T_radar[key][:3, 3])
    coh = {}
    for k in (1, 2, 5, 10):
        T = walk.world_T_radar[key + k]
        a = syn.clean_frame(carried_paths, T).numpy().ravel()
        b = syn.clean_frame(spec.trace(T[:3, 3]), T).numpy().ravel()
        coh[k] = float(np.abs(np.vdot(a, b)) / (np.linalg.norm(a) * np.linalg.norm(b)))
    moved = {k: float(np.linalg.norm(walk.world_T_radar[key + k][:3, 3] - walk.world_T_radar[key][:3, 3])) for k in coh}
    figures["carry_coherence_vs_frames"] = coh
    print("carried vs re-traced (specular paths), coherence |<a,b>|/|a||b| by frames from the keyframe: "
          + ", ".join(f"{k}: {coh[k]:.3f} ({100 * moved[k]:.1f} cm)" for k in coh))

    # Baseline against default in one run on this machine, so that load affects both alike: "before" =
    # Sionna's per-trace diffuse, no through-wall image returns, no receiver model, 4.0 counts of thermal
    # noise (what each default adds is measured by switching it off); "default" = everything on. The cabinet
    # room is scanned facing its east wall (the hidden cabinet).
    from sim.fmcw import FrontEnd
    from sim.receiver import Receiver

    del spec
    # each simulate builds and frees its own tracer: none of this process's others may be alive meanwhile
    figures["tracers_alive_before_end_to_end"] = no_other_tracer()
    assert figures["tracers_alive_before_end_to_end"] == 0, "a tracer of an earlier section is still alive"
    cab_dir = tmp / "cabinet_behind_drywall"
    scenes.builtin("cabinet_behind_drywall").save(cab_dir, preview=False)
    before = {"diffuse": "sionna", "through_wall": False,
              "front_end": FrontEnd(adc_noise_rms=4.0, receiver=Receiver.off())}
    for name, rdir, c, secs in (("before", room_dir, SimConfig(**before), args.seconds),
                                ("default", room_dir, cfg, args.seconds),
                                ("cabinet_before", cab_dir, SimConfig(scan_wall=1, **before), args.seconds),
                                ("cabinet_default", cab_dir, SimConfig(scan_wall=1), args.seconds),
                                ("rays_10x", room_dir, SimConfig(trace=TraceOptions(rays=200_000)), max(1.0, args.seconds / 3))):
        c = SimConfig(**{**c.__dict__, "seconds": secs})
        r = simulate(rdir, tmp / f"{name}.capture.h5", c, overwrite=True, progress=False)
        figures[f"end_to_end_{name}"] = r
        print(f"simulate {name}: {r['frames']} frames in {r['wall_s']:.1f} s = {r['frames_per_s']:.1f} frames/s wall, "
              f"{r['frames_per_cpu_s']:.1f} frames per CPU-second (trace+hidden {r['trace_s']:.1f} s, "
              f"synthesis+write {r['synth_and_write_s']:.1f} s; load {os.getloadavg()[0]:.1f})")
    for room_name, b, a in (("small_office", "before", "default"), ("cabinet_behind_drywall", "cabinet_before", "cabinet_default")):
        ratio = figures[f"end_to_end_{a}"]["cpu_s"] / figures[f"end_to_end_{b}"]["cpu_s"]
        figures[f"cpu_time_after_over_before_{room_name}"] = ratio
        print(f"{room_name}: CPU time with everything on / before = {ratio:.2f}")
    per_frame = figures["end_to_end_default"]["cpu_s"] / figures["end_to_end_default"]["frames"]
    wall_frame = figures["end_to_end_default"]["wall_s"] / figures["end_to_end_default"]["frames"]
    print(f"default: {per_frame * 1e3:.1f} CPU-ms per frame (tracing thread and synthesis together), "
          f"{wall_frame * 1e3:.1f} ms wall per frame = {0.02 / wall_frame:.2f}x real time (50 frames/s)")
    figures["realtime_factor"] = per_frame / 0.02
    figures["realtime_factor_wall"] = wall_frame / 0.02
    shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
