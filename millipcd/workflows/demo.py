"""``millipcd demo``: the whole pipeline on a built-in default, with pictures and metrics.

Stages: built-in room (scenes) -> simulated handheld scan (sim, a Capture) -> backprojection (coarse
cloud, the paper's "traditional" baseline) -> the shipped network (dense cloud) -> pictures, a viewer page
and metrics against the ground truth the scan could see.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from millipcd.metrics import cloud_metrics, gate_to_range
from millipcd.ply import write_ply


class _Stages:
    """Wall time of each stage, printed as it ends."""

    def __init__(self, echo):
        self.timings, self.echo = {}, echo

    def __call__(self, name):
        stages = self

        class _Stage:
            def __enter__(self):
                self.t0 = time.perf_counter()
                stages.echo(f"[demo] {name} ...")

            def __exit__(self, *exc):
                stages.timings[name] = round(time.perf_counter() - self.t0, 2)
                if exc[0] is None:
                    stages.echo(f"[demo] {name}: {stages.timings[name]:.1f} s")

        return _Stage()


def summary_text(metrics: dict) -> str:
    """What the demo prints of its metrics (also the README's demo figures, scripts/readme_figures.py)."""
    lines = [f"  against the ground truth the scan saw within {metrics['ground_truth_max_range_m']:g} m "
             f"(traditional gated to the same {metrics['coarse_gate_m']:g} m of the radar's path):"]
    for label, v in (("traditional (backprojection)", metrics["coarse"]), ("MilliPCD (network)", metrics["dense"])):
        lines.append(f"  {label:29s} {v['points']:6d} points  F@0.2 m {v['f_0.2']:.2f} (precision "
                     f"{v['precision_0.2']:.2f}, recall {v['recall_0.2']:.2f})  L1-ChD {v['l1_chamfer']:.3f} m  "
                     f"EMD {v['emd']:.3f} m")
    return "\n".join(lines)


DEMO_LOOPS = 2   # chirp loops per frame, as the shipped weights' training captures were simulated
# what `millipcd simulate` calls the SimConfig fields the demo sets
SIMULATE_FLAGS = {"seconds": "--seconds", "fps": "--fps", "seed": "--seed", "num_loops": "--loops"}


def settings_text(cfg, room_dir, scan) -> str:
    """The demo's simulation as the `millipcd simulate` command that makes the same scan, and each setting
    that differs from that command's defaults (SimConfig's)."""
    from sim.simulate import SimConfig

    default = SimConfig().to_dict()
    mine = cfg.to_dict()
    changed = [k for k in mine if mine[k] != default[k]]
    unknown = [k for k in changed if k not in SIMULATE_FLAGS]
    if unknown:
        raise ValueError(f"demo: SimConfig fields {unknown} have no `millipcd simulate` option")
    flags = " ".join(f"{SIMULATE_FLAGS[k]} {mine[k]:g}" for k in changed)
    why = {"num_loops": f"{cfg.num_loops} chirp loops per frame as the shipped weights were trained "
                        f"(simulate's default {default['num_loops']})"}
    notes = "; ".join(why.get(k, f"{SIMULATE_FLAGS[k]} {mine[k]:g} (default {default[k]:g})") for k in changed)
    return (f"the scan is `millipcd simulate {room_dir} -o {scan}{' ' + flags if flags else ''}`"
            + (f", which differs from simulate's defaults in: {notes}" if notes else ""))


def run_demo(out, room: str = "small_office", seconds: float = 8.0, seed: int = 0, checkpoint=None,
             progress: bool = True, echo=print) -> dict:
    """Run the demo into folder ``out``; returns the metrics dict that is also written to metrics.json."""
    import scenes
    from millipcd.capture import Capture
    from millipcd.imaging import image_capture
    from millipcd.reconstruct import reconstruct_with_checkpoint
    from millipcd.viz import render_clouds
    from millipcd.weights import default_checkpoint
    from sim.simulate import SimConfig, simulate

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stage = _Stages(echo)
    ckpt = Path(checkpoint) if checkpoint else default_checkpoint()
    with stage("room"):
        room_dir = out / "room"
        if not (room_dir / "room.json").exists():
            scenes.builtin(room).save(room_dir)
    scan = out / "scan.capture.h5"
    with stage("simulate"):
        sim_cfg = SimConfig(seconds=seconds, seed=seed, num_loops=DEMO_LOOPS)
        echo(f"[demo]   {settings_text(sim_cfg, room_dir, scan)}")
        done = False
        if scan.exists():
            try:
                with Capture(scan) as c:
                    done = c.num_frames == int(round(seconds * sim_cfg.fps)) and c.provenance.get("config") == sim_cfg.to_dict()
            except ValueError:
                done = False
        if not done:
            simulate(room_dir, scan, sim_cfg, resume=scan.exists(), progress=progress)
    with Capture(scan) as cap:
        # score against the same ground truth the network was trained for: the surfaces visible from the
        # scan within PatchConfig.max_range (the capture holds everything visible within 10 m)
        from millipcd.patches import PatchConfig

        gt_range = PatchConfig().max_range
        gt = cap.ground_truth[scenes.visible_points(scenes.load(room_dir), cap.world_T_radar,
                                                    max_range=gt_range, points=cap.ground_truth)]
        poses = cap.world_T_radar
        traj = poses[:, :3, 3]
        frames = cap.num_frames
        with stage("imaging"):
            coarse = image_capture(cap, mode="frame", progress=progress)
        with stage("network"):
            dense, info = reconstruct_with_checkpoint(cap, ckpt, seed=seed, progress=progress, coarse=coarse)
    if len(coarse) == 0 or len(dense) == 0:
        raise RuntimeError(f"{scan}: imaging or the network produced no points")
    with stage("outputs"):   # ~15 s: exact EMDs and two renderings, so each part says when it starts
        echo("[demo]   clouds -> coarse.ply, dense.ply, ground_truth.ply")
        coarse.save(out / "coarse.ply")
        dense.save(out / "dense.ply")
        write_ply(out / "ground_truth.ply", gt)
        # the coarse cloud as a user would crop it: within the ground truth's range of the radar's path
        gated = coarse.xyz[gate_to_range(coarse.xyz, traj, gt_range)]
        echo("[demo]   metrics (precision / recall / F, L1-Chamfer, exact EMD) -> metrics.json")
        metrics = {"room": room, "frames": frames, "seconds": seconds, "checkpoint": str(ckpt),
                   "coarse": cloud_metrics(gated, gt, seed=seed),
                   "coarse_ungated": cloud_metrics(coarse.xyz, gt, seed=seed),
                   "dense": cloud_metrics(dense.xyz, gt, seed=seed),
                   "ground_truth_points": int(len(gt)), "ground_truth_max_range_m": gt_range,
                   "coarse_gate_m": gt_range, "network": info}
        c, d = metrics["coarse"], metrics["dense"]
        clouds = {"ground truth": gt, "traditional (backprojection)": gated, "MilliPCD": dense.xyz}
        echo("[demo]   pictures -> demo.png, viewer.html")
        render_clouds(clouds, out / "demo.png", trajectory=traj,
                      title=f"{room}: {frames} frames ({seconds:g} s) - F@0.2 m traditional {c['f_0.2']:.2f} "
                            f"(P {c['precision_0.2']:.2f}, R {c['recall_0.2']:.2f}), MilliPCD {d['f_0.2']:.2f} "
                            f"(P {d['precision_0.2']:.2f}, R {d['recall_0.2']:.2f})")
        try:
            from millipcd.viewer import write_viewer_html

            # the page colours the coarse cloud by its SNR, intensity and frame: the PointCloud, not its xyz
            gated_cloud = coarse.select(gate_to_range(coarse.xyz, traj, gt_range))
            viewer_clouds = {**clouds, "traditional (backprojection)": gated_cloud}
            write_viewer_html(viewer_clouds, out / "viewer.html", title=f"MilliPCD demo: {room}", trajectory=traj,
                              poses=poses)
        except ImportError:
            pass
    metrics["timings_s"] = stage.timings
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return metrics
