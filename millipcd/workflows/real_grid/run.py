"""``run_grid_scan``: the real grid scan's stages in order (the package's docstring lists them), each timed,
their outputs written into one folder."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from millipcd.metrics import cloud_metrics
from millipcd.workflows.real_grid.depth import crop, voxel_downsample
from millipcd.workflows.real_grid.figure import compare_figure
from millipcd.workflows.real_grid.profiles import profile_peaks, range_profile
from millipcd.workflows.real_grid.recording import (COARSE_DYNAMIC_RANGE_DB, DEPTH_FILE, FOV_DEG, R_MAX, R_MIN,
                                                    aperture_config, check_grid_capture, default_recording)
from millipcd.workflows.real_grid.registration import registered_depth
from millipcd.workflows.real_grid.simulate import simulate_grid
from millipcd.workflows.real_grid.targets import depth_angles, target_places


def run_grid_scan(capture, out, recording=None, checkpoint=None, simulate: bool = True, network: bool = True,
                  rays: int = 20_000, seed: int = 0, echo=print) -> dict:
    """Write depth.ply, coarse.ply, dense.ply (if ``network``), sim.capture.h5 (if ``simulate``), compare.png
    and metrics.json into ``out`` for a grid ``capture``; returns the metrics dict."""
    from millipcd.capture import Capture
    from millipcd.imaging.aperture import image_aperture
    from millipcd.ply import write_ply

    out = Path(out)
    recording = Path(recording) if recording is not None else default_recording()
    if not (recording / DEPTH_FILE).is_file():
        raise FileNotFoundError(f"{recording / DEPTH_FILE}: no depth image (pass --recording)")
    with Capture(capture) as cap:
        check_grid_capture(cap, recording)
    out.mkdir(parents=True, exist_ok=True)
    timings = {}

    def stage(name, t0):
        timings[name] = round(time.time() - t0, 1)
        echo(f"[grid-scan] {name}: {timings[name]:.1f} s")

    cfg = aperture_config()
    det = cfg.replace(dynamic_range_db=COARSE_DYNAMIC_RANGE_DB)
    with Capture(capture) as cap:
        # 1. the coherent image over all positions and its detections; the range profile of the centre position
        radar, poses = cap.radar, np.asarray(cap.world_T_radar)
        t0 = time.time()
        adc = cap.adc[:]
        image = image_aperture(adc, poses, radar, cfg)
        coarse = image.points(det)
        stage("aperture image", t0)
        centre = int(np.argmin(np.linalg.norm(poses[:, :3, 3], axis=1)))
        profile = range_profile(adc[centre], radar)
        # 2. the depth image as ground truth, registered to the coarse cloud
        t0 = time.time()
        depth, offset, reg = registered_depth(recording, coarse)
        write_ply(out / "depth.ply", depth.astype(np.float32))
        coarse.save(out / "coarse.ply")
        stage("depth ground truth", t0)
        metrics = {"capture": str(capture), "recording": str(recording), "frames": int(cap.num_frames),
                   "channels": image.channels,
                   "frame": "radar frame of the array centre (+x boresight, +y left, +z up)",
                   "crop": {"fov_deg": list(FOV_DEG), "range_m": [R_MIN, R_MAX]},
                   "camera_offset_m": [round(float(v), 3) for v in offset], "registration": reg,
                   "depth_points": int(len(depth)), "range_profile_peaks": profile_peaks(*profile),
                   "targets": target_places(image), "depth_targets": depth_angles(recording),
                   "range_bin_m": round(float(radar.range_resolution), 4)}
        metrics["coarse"] = cloud_metrics(crop(coarse.xyz), depth, with_emd=False)
        clouds = {"coarse": coarse.xyz}
        # 3. the shipped network on the capture
        if network:
            t0 = time.time()
            dense, info = _network_cloud(cap, checkpoint, seed, out)
            dense.save(out / "dense.ply")
            clouds["dense"] = dense.xyz
            metrics["dense"] = cloud_metrics(crop(dense.xyz), depth, with_emd=False)
            metrics["network"] = info
            stage("network", t0)
    # 4. the office simulated along the same grid, imaged the same way
    sim_image = sim_profile = None
    if simulate:
        t0 = time.time()
        sim_path, sim_report = _simulate_office(out, radar, poses, seed, rays)
        stage("simulation", t0)
        t0 = time.time()
        with Capture(sim_path) as sc:
            sim_adc = sc.adc[:]
            sim_gt = sc.ground_truth
        sim_image = image_aperture(sim_adc, poses, radar, cfg)
        sim_coarse = sim_image.points(det)
        sim_profile = range_profile(sim_adc[centre], radar)
        metrics["sim"] = {"report": sim_report, "points": int(len(sim_coarse)),
                          "targets": target_places(sim_image), "range_profile_peaks": profile_peaks(*sim_profile),
                          "coarse_vs_depth": cloud_metrics(crop(sim_coarse.xyz), depth, with_emd=False)}
        if sim_gt is not None:
            metrics["sim"]["coarse_vs_sim_ground_truth"] = cloud_metrics(crop(sim_coarse.xyz),
                                                                         voxel_downsample(crop(sim_gt)), with_emd=False)
        clouds["sim"] = sim_coarse.xyz
        stage("simulated image", t0)
    # 5. the figure and the metrics
    t0 = time.time()
    compare_figure(out / "compare.png", recording, image, sim_image, clouds, depth, profile, sim_profile, metrics)
    stage("compare.png", t0)
    metrics["timings_s"] = timings
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return metrics


def network_capture(capture, output) -> tuple[Path, dict]:
    """(the capture the network takes for grid ``capture``, info ``{"stacked_rows": 1 or 2[, "not_stacked"]}``).

    The network takes per-position (frame-mode) coarse points, as in training, not the aperture image. With one
    row of virtual channels (TX1 and TX3) a position has no elevation aperture, so two vertically adjacent
    positions are imaged as one frame of a two-row array, as every frame of the ISK it was trained on is
    (``hardware.grid.stack_rows``, written to ``output``). A capture whose radar has elevation already is
    returned as it is; one that cannot be paired (e.g. an odd number of positions per stop) too, with the
    reason. ``hw grid-scan`` and ``benchmarks/finetune_real_grid.py`` both take their input from here."""
    from hardware.grid import stack_rows
    from millipcd.capture import Capture

    capture = Path(capture)
    with Capture(capture) as cap:
        has_rows = len(set(np.round(cap.radar.virtual_positions[:, 2], 6))) > 1
    if has_rows:
        return capture, {"stacked_rows": 1}
    try:
        return stack_rows(capture, output, overwrite=True, log=lambda *_: None), {"stacked_rows": 2}
    except ValueError as e:
        return capture, {"stacked_rows": 1, "not_stacked": str(e)}


def _network_cloud(cap, checkpoint, seed: int, out: Path):
    """(dense PointCloud in the capture's world frame, info: the checkpoint and the reconstruction's figures) of
    the network (``checkpoint``, default the shipped weights) at its own patch settings, on
    :func:`network_capture`'s input."""
    from millipcd.capture import Capture
    from millipcd.reconstruct import reconstruct_with_checkpoint

    rows_path = out / ".rows.capture.h5"
    try:
        path, how = network_capture(cap.path, rows_path)
        with Capture(path) as rows:
            dense, info = reconstruct_with_checkpoint(rows, checkpoint or None, seed=seed, progress=False)
    finally:
        rows_path.unlink(missing_ok=True)
    return dense, {"checkpoint": info.pop("checkpoint"), **how, **info}


def _simulate_office(out: Path, radar, poses, seed: int, rays: int) -> tuple[Path, dict]:
    """(out/sim.capture.h5, simulate_grid's report): ``scenes.builtin("grid_scan_office")`` saved to out/room and
    simulated at the capture's ``poses`` float64 [F, 4, 4]."""
    import scenes
    from scenes.grid_office import room_T_radar

    room_dir = out / "room"
    scenes.builtin("grid_scan_office").save(room_dir)
    sim_path = out / "sim.capture.h5"
    return sim_path, simulate_grid(room_dir, sim_path, radar, poses, room_T_radar(), seed=seed, rays=rays)
