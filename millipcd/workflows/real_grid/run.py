"""The real grid scan end to end (``millipcd hw grid-scan``, ``examples/real_grid_scan.sh``).

Input: a capture made by ``millipcd hw import-grid`` of ``iwr6843isk_sar_grid_zhuoming34`` (the IWR6843ISK
moved to 3 x 64 positions in front of an office scene) and that recording's ZED Mini depth image.
Stages, everything in the radar frame of the array centre (+x boresight, +y left, +z up), which is the
capture's world frame:

1. the backprojection over all positions (``millipcd.imaging.aperture``): one coherent image, its
   detections = the coarse cloud;
2. the depth image as points (``hardware.depthcam``), moved by a camera-to-radar offset estimated by
   registering the coarse cloud to it (``register_offset``: a bounded grid search), cropped to the radar's
   field of view and range;
3. the shipped network on the capture (``millipcd.reconstruct.reconstruct_capture``, the demo's path);
4. the same scene built from boxes (``scenes.builtin("grid_scan_office")``) simulated along the same grid
   with the same radar profile and imaged the same way;
5. metrics (``millipcd.metrics.cloud_metrics`` without EMD: P/R/F at 0.1/0.2/0.3 m, L1-ChD) and ``compare.png``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from millipcd.imaging.grid import ImagingConfig
from millipcd.metrics import cloud_metrics

RECORDING_NAME = "iwr6843isk_sar_grid_zhuoming34"
# The field of view shared by the radar image and the ZED Mini's 720p image (f = 700 px: +-42.4 deg
# horizontally, +-27.2 deg vertically), and the range that holds the scene (the wall at ~3.2 m).
FOV_DEG = (40.0, 25.0)
R_MIN, R_MAX = 0.5, 4.0
# bounds of the camera-to-radar offset search [m]: a plausible few centimetres ("the camera sat next to the
# radar"). Wider bounds do not help: the radar's strongest returns (the chair's seat mechanism, the wall
# under the TV, the TV, which has no valid depth) are not the surfaces the camera sees, and the cost over
# +-0.3 m is flat within 10 % (docs/real_grid_scan.md)
OFFSET_BOUNDS = {"x": (-0.05, 0.05), "y": (-0.05, 0.05), "z": (-0.05, 0.05)}


def default_recording() -> Path:
    """``../shared/testdata/real_captures/iwr6843isk_sar_grid_zhuoming34`` next to the checkout."""
    return Path(__file__).resolve().parents[2].parent / "shared" / "testdata" / "real_captures" / RECORDING_NAME


def aperture_config(dr: float | None = None) -> ImagingConfig:
    """Imaging grid of the synthetic aperture: 0.5-4 m in range-resolution steps, +-40 deg azimuth in 2 deg
    (24-channel horizontal aperture: 4.8 deg resolution), +-25 deg elevation in 1 deg (64 vertical positions
    at lambda/2: 1.8 deg); detection as the per-frame default (12 dB SNR, 20 dB dynamic range, local maxima)."""
    return ImagingConfig(r_min=R_MIN, r_max=R_MAX, dr=dr, az_limits=(-FOV_DEG[0], FOV_DEG[0]), az_step=2.0,
                         el_limits=(-FOV_DEG[1], FOV_DEG[1]), el_step=1.0)


# ---- depth camera ground truth -------------------------------------------------------------------
def depth_points(recording, stride: int = 2):
    """float64 [M, 3] the ZED depth image as points in radar axes with a zero offset (camera at the array
    centre), and the Pinhole used (f = 700 px, principal point at the image centre)."""
    from hardware.depthcam import ZED_MINI_720P_FOCAL_PX, Pinhole, depth_to_points, read_depth_mat

    depth = read_depth_mat(Path(recording) / "depth" / "depth000001.mat")
    cam = Pinhole.centred(ZED_MINI_720P_FOCAL_PX, depth.shape[1], depth.shape[0])
    return depth_to_points(depth, cam, stride=stride), cam


def crop(points, fov=FOV_DEG, r_min: float = R_MIN, r_max: float = R_MAX) -> np.ndarray:
    """The points [M, 3] (radar frame) inside the field of view and range."""
    from hardware.depthcam import crop_to_view

    p = np.asarray(points)
    return p[crop_to_view(p, fov, r_min, r_max)]


def voxel_downsample(points, voxel: float = 0.02) -> np.ndarray:
    """One point (the first) per ``voxel`` [m] cube."""
    p = np.asarray(points)
    _, first = np.unique(np.floor(p / voxel).astype(np.int64), axis=0, return_index=True)
    return p[np.sort(first)]


def register_offset(radar_points, depth_cloud, bounds=OFFSET_BOUNDS, step: float = 0.01, cap: float = 0.3,
                    weights=None) -> tuple[np.ndarray, dict]:
    """Camera-to-radar offset t [3] [m] (p_radar = p_camera_axes + t) minimising the mean distance from the
    radar points [N, 3] to the (offset, cropped) depth cloud [M, 3], each distance capped at ``cap`` [m]
    (robust to radar points with no depth counterpart); exhaustive search on a ``step`` grid within
    ``bounds``. Translation only: the camera is taken to look along the radar's boresight.
    Returns (t, info: cost at t, cost at zero offset, the grid)."""
    q = np.asarray(radar_points, dtype=np.float64)
    w = np.ones(len(q)) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    tree = cKDTree(np.asarray(depth_cloud, dtype=np.float64))
    axes = [np.round(np.arange(lo, hi + step / 2, step), 6) for lo, hi in (bounds["x"], bounds["y"], bounds["z"])]
    best, best_cost = None, np.inf
    costs = {}
    for tx in axes[0]:
        for ty in axes[1]:
            for tz in axes[2]:
                t = np.array([tx, ty, tz])
                d = tree.query(q - t, distance_upper_bound=cap)[0]
                c = float(np.sum(w * np.minimum(d, cap)))
                costs[(tx, ty, tz)] = c
                if c < best_cost:
                    best, best_cost = t, c
    zero = float(np.sum(w * np.minimum(tree.query(q, distance_upper_bound=cap)[0], cap)))
    at_bound = [k for k, (v, (lo, hi)) in enumerate(zip(best, (bounds["x"], bounds["y"], bounds["z"])))
                if np.isclose(v, lo) or np.isclose(v, hi)]
    return best, {"cost_m": round(best_cost, 4), "cost_at_zero_offset_m": round(zero, 4), "step_m": step,
                  "cap_m": cap, "bounds_m": {k: list(v) for k, v in bounds.items()},
                  "at_bound_axes": ["xyz"[k] for k in at_bound]}


MIN_REGISTRATION_GAIN = 0.05


def choose_offset(offset, info, min_gain: float = MIN_REGISTRATION_GAIN) -> tuple[np.ndarray, dict]:
    """The registered offset if it is determined: it lowers the cost by at least ``min_gain`` (relative) and
    lies inside the bounds, not on them; otherwise the stated offset 0 (camera at the array centre), with
    the reason in ``info["used"]``."""
    info = dict(info)
    gain = 1 - info["cost_m"] / max(info["cost_at_zero_offset_m"], 1e-12)
    info["relative_gain"] = round(gain, 4)
    info["estimated_m"] = [round(float(v), 3) for v in offset]
    if gain >= min_gain and not info["at_bound_axes"]:
        info["used"] = "registered"
        return np.asarray(offset, dtype=np.float64), info
    info["used"] = (f"stated 0 (registration not determined: cost {gain:.1%} below the zero offset's, "
                    f"{'at the bound on ' + ','.join(info['at_bound_axes']) if info['at_bound_axes'] else 'inside the bounds'})")
    return np.zeros(3), info


# ---- simulation along the grid --------------------------------------------------------------------
def simulate_grid(room_dir, out_path, radar, world_T_radar, room_T_world, seed: int = 0, rays: int = 20_000,
                  keyframe_every: int = 16, noise: bool = True, progress: bool = False) -> dict:
    """Simulate a static grid scan: one Sionna trace per ``keyframe_every`` positions (the middle one) with
    what the training simulator adds to it (``sim.simulate.keyframe_paths`` at the default ``SimConfig``:
    world-fixed diffuse scatter, hidden scatter and through-wall returns), every position synthesised from
    those paths at its own pose (``sim.fmcw``), written as a Capture whose world frame is the real capture's
    (``world_T_radar`` [F, 4, 4]); ``room_T_world`` [4, 4] places that frame in the room. Ground truth: the
    room's visible surface points, in the capture's world frame."""
    import torch

    import scenes
    from millipcd.capture import CaptureWriter
    from sim.fmcw import FrontEnd, Synthesizer
    from sim.hidden import HiddenScatterers
    from sim.raytrace import RoomTracer, TraceOptions, sionna_versions
    from sim.receiver import noise_rms_for
    from sim.simulate import SimConfig, keyframe_paths, visible_ground_truth

    room = scenes.load(room_dir)   # the one scene-folder reader; sim takes a scenes.Room
    poses = np.asarray(world_T_radar, dtype=np.float64)
    room_poses = room_T_world @ poses
    config = SimConfig(trace=TraceOptions(rays=rays), seed=seed)
    tracer = RoomTracer(room, radar.center_frequency, config.trace)
    hidden = HiddenScatterers(room, tracer, spacing=config.hidden_spacing, seed=seed)
    # thermal noise at this recording's sample rate (FrontEnd's default is the 7.2 Msps preset's)
    front_end = FrontEnd(adc_noise_rms=noise_rms_for(radar.sample_rate))
    syn = Synthesizer(radar, front_end)
    world_T_room = np.linalg.inv(room_T_world)
    gt = visible_ground_truth(room, room_poses[:: max(1, len(poses) // 8)], (60.0, 30.0), 10.0)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    t0 = time.time()
    try:
        with CaptureWriter(out_path, radar=radar, source="sim", overwrite=True, provenance={
                "generator": "millipcd hw grid-scan (simulate_grid)", "room": str(Path(room_dir).resolve()),
                "seed": seed, "rays": rays, "keyframe_every": keyframe_every, "versions": sionna_versions(),
                "adc_noise_rms": front_end.adc_noise_rms, "config": config.to_dict(),
                "room_T_world": np.asarray(room_T_world).tolist()}) as w:
            if gt is not None:
                w.set_ground_truth((gt @ world_T_room[:3, :3].T + world_T_room[:3, 3]).astype(np.float32))
            n = len(poses)
            for a in range(0, n, keyframe_every):
                block = range(a, min(a + keyframe_every, n))
                key = block[len(block) // 2]
                paths = tracer.trace(room_poses[key, :3, 3], seed=int(seed * 100003 + a))
                paths, _ = keyframe_paths(paths, hidden, room_poses[key], config)
                for f in block:
                    g = torch.Generator().manual_seed(int(np.random.SeedSequence([seed, f, 7]).generate_state(1)[0]))
                    adc = syn.frame(paths, room_poses[f], np.zeros(3), generator=g, noise=noise)
                    w.append(adc, f * radar.frame_period, poses[f])
    finally:
        torch.set_num_threads(threads)
    return {"frames": len(poses), "traces": (len(poses) + keyframe_every - 1) // keyframe_every,
            "wall_s": round(time.time() - t0, 1)}


# ---- range profiles and the targets' places -------------------------------------------------------
def range_profile(adc_frame, radar) -> tuple[np.ndarray, np.ndarray]:
    """(ranges float64 [N] [m], magnitude float64 [N]): the Hann range FFT (``millipcd.rangefft``, a unit
    tone reads 1) of one frame complex [loop, tx, rx, sample], magnitude averaged over loops, TX and RX."""
    from millipcd.rangefft import range_axis, range_spectrum

    x = np.asarray(adc_frame).reshape(-1, radar.num_samples)
    return range_axis(radar), np.abs(range_spectrum(x, "hann")).mean(0)


def profile_peaks(ranges, mag, n: int = 6, min_separation: int = 2) -> list[dict]:
    """The ``n`` strongest local maxima of a range profile beyond 0.3 m: range [m] and dB over the median."""
    med = np.median(mag)
    order = np.argsort(mag)[::-1]
    out: list[int] = []
    for i in order:
        if ranges[i] < 0.3 or not (0 < i < len(mag) - 1) or mag[i] < mag[i - 1] or mag[i] < mag[i + 1]:
            continue
        if all(abs(i - j) > min_separation for j in out):
            out.append(int(i))
        if len(out) == n:
            break
    return [{"range_m": round(float(ranges[i]), 3), "db_over_median": round(float(20 * np.log10(mag[i] / med)), 1)}
            for i in out]


# range windows [m] around the peaks at 1.80 and 3.16 m (docs/real_grid_scan.md)
TARGETS = {"chair": (1.6, 2.0), "wall": (2.9, 3.4)}


def target_places(image, windows=TARGETS) -> dict:
    """Strongest voxel of an ApertureImage in each range window: range [m], azimuth and elevation [deg]."""
    g = image.grid
    out = {}
    for name, (lo, hi) in windows.items():
        sel = (g.ranges >= lo) & (g.ranges <= hi)
        sub = image.magnitude[sel]
        i, a, e = np.unravel_index(int(sub.argmax()), sub.shape)
        out[name] = {"range_m": round(float(g.ranges[sel][i]), 3), "azimuth_deg": round(float(np.degrees(g.azimuths[a])), 1),
                     "elevation_deg": round(float(np.degrees(g.elevations[e])), 1)}
    return out


def depth_angles(recording, windows=None) -> dict:
    """Where the depth image puts the chair: the azimuth/elevation span [deg] of its pixels between 1.4 and
    1.75 m of depth in the image's centre columns (the chair is the only object at that depth there)."""
    from hardware.depthcam import ZED_MINI_720P_FOCAL_PX, read_depth_mat

    d = read_depth_mat(Path(recording) / "depth" / "depth000001.mat")
    h, w = d.shape
    v, u = np.mgrid[0:h, 0:w]
    f = ZED_MINI_720P_FOCAL_PX
    sel = (d >= 1.4) & (d <= 1.75) & (u > 0.3 * w) & (u < 0.7 * w) & (v < 0.75 * h)
    az = np.degrees(np.arctan(-(u[sel] - (w - 1) / 2) / f))
    el = np.degrees(np.arctan(-(v[sel] - (h - 1) / 2) / f))
    return {"chair": {"azimuth_deg": [round(float(np.percentile(az, 5)), 1), round(float(np.percentile(az, 95)), 1)],
                      "elevation_deg": [round(float(np.percentile(el, 5)), 1), round(float(np.percentile(el, 95)), 1)],
                      "depth_m": round(float(np.median(d[sel])), 3)}}


# ---- the whole run -----------------------------------------------------------------------------
COARSE_DYNAMIC_RANGE_DB = 30.0   # the aperture's Hann taper puts sidelobes near -30 dB: keep 30 dB of the image


def run_grid_scan(capture, out, recording=None, checkpoint=None, simulate: bool = True, network: bool = True,
                  rays: int = 20_000, seed: int = 0, echo=print) -> dict:
    """Write depth.ply, coarse.ply, dense.ply (if ``network``), sim.capture.h5 (if ``simulate``), compare.png
    and metrics.json into ``out`` for a grid ``capture``; returns the metrics dict."""
    from millipcd.capture import Capture
    from millipcd.imaging.aperture import image_aperture
    from millipcd.ply import write_ply

    out = Path(out)
    recording = Path(recording) if recording is not None else default_recording()
    if not (recording / "depth" / "depth000001.mat").is_file():
        raise FileNotFoundError(f"{recording / 'depth' / 'depth000001.mat'}: no depth image (pass --recording)")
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
        radar, poses = cap.radar, np.asarray(cap.world_T_radar)
        t0 = time.time()
        adc = cap.adc[:]
        image = image_aperture(adc, poses, radar, cfg)
        coarse = image.points(det)
        stage("aperture image", t0)
        centre = int(np.argmin(np.linalg.norm(poses[:, :3, 3], axis=1)))
        r_axis, prof = range_profile(adc[centre], radar)
        t0 = time.time()
        raw, _ = depth_points(recording)
        near = voxel_downsample(crop(raw, fov=(FOV_DEG[0] + 5, FOV_DEG[1] + 5), r_min=R_MIN - 0.2, r_max=R_MAX + 0.2))
        offset, reg = choose_offset(*register_offset(coarse.xyz, near, weights=coarse.intensity))
        depth = voxel_downsample(crop(raw + offset))
        write_ply(out / "depth.ply", depth.astype(np.float32))
        coarse.save(out / "coarse.ply")
        stage("depth ground truth", t0)
        metrics = {"capture": str(capture), "recording": str(recording), "frames": int(cap.num_frames),
                   "channels": image.channels, "frame": "radar frame of the array centre (+x boresight, +y left, +z up)",
                   "crop": {"fov_deg": list(FOV_DEG), "range_m": [R_MIN, R_MAX]},
                   "camera_offset_m": [round(float(v), 3) for v in offset], "registration": reg,
                   "depth_points": int(len(depth)), "range_profile_peaks": profile_peaks(r_axis, prof),
                   "targets": target_places(image), "depth_targets": depth_angles(recording),
                   "range_bin_m": round(float(radar.range_resolution), 4)}
        metrics["coarse"] = cloud_metrics(crop(coarse.xyz), depth, with_emd=False)
        clouds = {"coarse": coarse.xyz}
        if network:
            t0 = time.time()
            from millipcd.model import load_checkpoint
            from millipcd.reconstruct import reconstruct_capture
            from millipcd.weights import default_checkpoint, patch_settings

            ckpt = Path(checkpoint) if checkpoint else default_checkpoint()
            model, _ = load_checkpoint(ckpt)
            settings = patch_settings(ckpt)
            # the network takes per-position (frame-mode) coarse points, as in training, not the aperture image
            dense, info = reconstruct_capture(cap, model, poses=settings["poses"], seed=seed, progress=False,
                                              input_max_range=settings["input_max_range"])
            dense.save(out / "dense.ply")
            clouds["dense"] = dense.xyz
            metrics["dense"] = cloud_metrics(crop(dense.xyz), depth, with_emd=False)
            metrics["network"] = {"checkpoint": str(ckpt), **info}
            stage("network", t0)
    sim_image = None
    if simulate:
        t0 = time.time()
        import scenes
        from scenes.grid_office import room_T_radar

        room_dir = out / "room"
        scenes.builtin("grid_scan_office").save(room_dir)
        sim_path = out / "sim.capture.h5"
        sim_report = simulate_grid(room_dir, sim_path, radar, poses, room_T_radar(), seed=seed, rays=rays)
        stage("simulation", t0)
        t0 = time.time()
        with Capture(sim_path) as sc:
            sim_adc = sc.adc[:]
            sim_gt = sc.ground_truth
        sim_image = image_aperture(sim_adc, poses, radar, cfg)
        sim_coarse = sim_image.points(det)
        sim_r, sim_prof = range_profile(sim_adc[centre], radar)
        metrics["sim"] = {"report": sim_report, "points": int(len(sim_coarse)), "targets": target_places(sim_image),
                          "range_profile_peaks": profile_peaks(sim_r, sim_prof),
                          "coarse_vs_depth": cloud_metrics(crop(sim_coarse.xyz), depth, with_emd=False)}
        if sim_gt is not None:
            metrics["sim"]["coarse_vs_sim_ground_truth"] = cloud_metrics(crop(sim_coarse.xyz),
                                                                         voxel_downsample(crop(sim_gt)), with_emd=False)
        clouds["sim"] = sim_coarse.xyz
        stage("simulated image", t0)
    t0 = time.time()
    compare_figure(out / "compare.png", recording, image, sim_image, clouds, depth, (r_axis, prof),
                   None if sim_image is None else (sim_r, sim_prof), metrics)
    stage("compare.png", t0)
    metrics["timings_s"] = timings
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return metrics


def check_grid_capture(cap, recording) -> None:
    """An InputError naming the capture unless its provenance says `hw import-grid` made it of ``recording``
    (its folder or one inside it, such as RECORDING/sardata; or a folder of that name moved elsewhere):
    grid-scan compares a capture with that recording's depth image, so any other gives figures of an unrelated
    scene."""
    from millipcd.errors import InputError

    prov = cap.provenance
    generator, folder = str(prov.get("generator", "")), prov.get("folder")
    made_by = f"made by {generator!r}" if generator else f"a {cap.source or 'unknown'} capture with no generator"
    if "hw import-grid" not in generator or not folder:
        raise InputError(f"{cap.path}: not a grid recording ({made_by}); grid-scan takes a capture that "
                         f"`millipcd hw import-grid` made from {recording}")
    folder, rec = Path(folder), Path(recording)
    inside = rec.resolve() in (folder.resolve(), *folder.resolve().parents)
    if not inside and rec.name not in (folder.name, folder.parent.name):
        raise InputError(f"{cap.path}: a grid recording of {folder}, not of {recording} (pass the recording that "
                         f"holds it as --recording)")


def _front(image):
    """dB image [Ne, Na] (max over range) and its extent (az left..right, el bottom..top) [deg]."""
    g = image.grid
    m = image.magnitude.max(0).T
    db = 20 * np.log10(m / m.max() + 1e-12)
    az, el = np.degrees(g.azimuths), np.degrees(g.elevations)
    return db, (az[0], az[-1], el[0], el[-1])


def compare_figure(path, recording, real, sim, clouds, depth, profile, sim_profile, metrics) -> Path:
    """compare.png: depth image | real radar image | simulated radar image (front views, max over range, the
    camera's angles) over range profiles | top views of the real and simulated images | the network's
    output over the depth cloud."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hardware.depthcam import ZED_MINI_720P_FOCAL_PX, read_depth_mat

    d = read_depth_mat(Path(recording) / "depth" / "depth000001.mat")
    h, w = d.shape
    f = ZED_MINI_720P_FOCAL_PX
    ext_cam = (np.degrees(np.arctan((w - 1) / 2 / f)), -np.degrees(np.arctan((w - 1) / 2 / f)),
               -np.degrees(np.arctan((h - 1) / 2 / f)), np.degrees(np.arctan((h - 1) / 2 / f)))
    # without a simulation its two panels go: depth | real | profiles over real top view | coarse | network
    sim_cols = sim is not None
    fig, grid = plt.subplots(2, 4 if sim_cols else 3, figsize=(19 if sim_cols else 14.5, 8.2))
    ax = np.empty((2, 4), dtype=object)
    top_cols = [0, 1, 2, 3] if sim_cols else [0, None, 1, 2]
    for row in range(2):
        cols = [0, 1, 2, 3] if sim_cols else [0, 1, None, 2]
        for k in range(4):
            c = (cols if row == 0 else top_cols)[k]
            ax[row, k] = grid[row, c] if c is not None else None
    im0 = ax[0, 0].imshow(np.clip(d, 0, 4.0), cmap="turbo", extent=ext_cam, aspect="auto", vmin=0.5, vmax=4.0)
    ax[0, 0].set_title("ZED Mini depth [m] (TV: no valid depth)")
    fig.colorbar(im0, ax=ax[0, 0], fraction=0.04)
    for k, (name, image) in enumerate((("real radar", real), ("simulated radar", sim))):
        a = ax[0, 1 + k]
        if image is None:
            continue
        db, ext = _front(image)
        a.imshow(db, origin="lower", extent=ext, cmap="jet", vmin=-30, vmax=0, aspect="auto")
        a.set_xlim(ext_cam[0], ext_cam[1])
        a.set_ylim(ext_cam[2], ext_cam[3])
        t = target_places(image)
        for tname, p in t.items():
            a.plot(p["azimuth_deg"], p["elevation_deg"], "w+", ms=12, mew=2)
            a.annotate(f"{tname} {p['range_m']:.2f} m", (p["azimuth_deg"], p["elevation_deg"]), color="w",
                       xytext=(-60 if p["azimuth_deg"] < -20 else 5, -12 if tname == "chair" else 6),
                       textcoords="offset points", fontsize=9)
        a.set_title(f"{name} image, max over range [dB]", fontsize=10)
    for a in (ax[0, 0], ax[0, 1], ax[0, 2]):
        if a is not None:
            a.set_xlabel("azimuth [deg] (left +)")
            a.set_ylabel("elevation [deg]")
            a.axvline(0, color="w", lw=0.5, alpha=0.5)
    # range profiles
    a = ax[0, 3]
    r, p = profile
    a.plot(r, 20 * np.log10(p / np.median(p)), label="real (centre position)")
    if sim_profile is not None:
        rs, ps = sim_profile
        a.plot(rs, 20 * np.log10(ps / np.median(ps)), label="simulated", alpha=0.8)
    a.set_xlim(0, 5)
    a.set_xlabel("range [m]")
    a.set_ylabel("dB over median")
    a.set_title("range profiles (one position, Hann)")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    # top views
    for k, (name, image) in enumerate((("real", real), ("simulated", sim))):
        a = ax[1, k]
        if image is None:
            continue
        g = image.grid
        m = image.magnitude.max(2)
        db = 20 * np.log10(m / m.max() + 1e-12)
        A, R = np.meshgrid(g.azimuths, g.ranges)
        a.pcolormesh(R * np.sin(A), R * np.cos(A), db, cmap="jet", vmin=-30, vmax=0, shading="auto")
        a.scatter(depth[:, 1], depth[:, 0], s=0.05, c="w", alpha=0.3)
        a.set_xlim(2.2, -2.2)
        a.set_ylim(0, R_MAX)
        a.set_aspect("equal")
        n = len(clouds.get("coarse" if k == 0 else "sim", []))
        a.set_title(f"{name} image from above ({n} points); depth: white", fontsize=9)
        a.set_xlabel("y [m] (left +)")
        a.set_ylabel("x [m] (boresight)")
    # clouds: coarse and dense over depth, top and side
    for k, (name, key) in enumerate((("coarse (aperture)", "coarse"), ("network (shipped weights)", "dense"))):
        a = ax[1, 2 + k]
        a.scatter(depth[:, 1], depth[:, 0], s=0.1, c="0.7", label="depth")
        if key in clouds:
            c = crop(clouds[key])
            sc = a.scatter(c[:, 1], c[:, 0], s=3 if key == "dense" else 8, c=c[:, 2], cmap="viridis", vmin=-0.8, vmax=1.2)
            m = metrics.get(key, {})
            a.set_title(f"{name}: {len(c)} pts\nF@0.2 m {m.get('f_0.2', 0):.2f}, L1-ChD {m.get('l1_chamfer') or 0:.2f} m",
                        fontsize=9)
            if key == "dense":
                fig.colorbar(sc, ax=a, fraction=0.04, label="z [m]")
        else:
            a.set_title(f"{name}: not run", fontsize=9)
        a.set_xlim(2.2, -2.2)
        a.set_ylim(0, R_MAX)
        a.set_aspect("equal")
        a.set_xlabel("y [m] (left +)")
    fig.suptitle(f"IWR6843ISK grid scan ({metrics['frames']} positions, {metrics['channels']} channels) vs its "
                 f"ZED Mini depth image; radar frame of the array centre, camera offset "
                 f"{[round(v * 100, 1) for v in metrics['camera_offset_m']]} cm", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=62)
    plt.close(fig)
    return Path(path)


# ---- how the grid steps were established ------------------------------------------------------------
def focus_scan(capture, axis: str, factors, unit: float | None = None) -> list[dict]:
    """Focus of the chair for trial grid steps: for each factor k, the grid is re-posed with step k * unit
    along ``axis`` ("v": vertical, stop 2's 64 positions only; "h": horizontal, all stops, every 4th
    vertical position) and imaged on a fine grid around the chair (1.72-1.84 m); returns the peak magnitude
    (the coherent gain: largest when the assumed positions match the true ones) and where it lies.
    ``unit`` defaults to lambda/2 at 62 GHz. Reads the capture's provenance for the grid's shape and the
    other step."""
    from hardware.grid import HALF_WAVELENGTH_62GHZ, grid_poses
    from millipcd.capture import Capture
    from millipcd.imaging.aperture import image_aperture
    from millipcd.imaging.grid import PolarGrid

    unit = HALF_WAVELENGTH_62GHZ if unit is None else unit
    with Capture(capture) as cap:
        grid = cap.provenance["grid"]
        n_h, n_s = grid["stops"], grid["positions_per_stop"]
        adc, radar = cap.adc[:], cap.radar
    idx = np.arange(n_h * n_s).reshape(n_h, n_s)
    if axis == "v":
        sel = idx[n_h // 2]
        g = PolarGrid(np.arange(1.72, 1.841, 0.01), np.radians(np.arange(-8, 4.1, 1.0)), np.radians(np.arange(-20, 2.1, 0.25)))
    elif axis == "h":
        sel = idx[:, ::4].reshape(-1)
        g = PolarGrid(np.arange(1.72, 1.841, 0.01), np.radians(np.arange(-20, 16.1, 0.5)), np.radians(np.arange(-12, -5.9, 1.0)))
    else:
        raise ValueError(f"axis must be 'v' or 'h' (got {axis!r})")
    out = []
    for k in factors:
        step_h, step_v = (grid["step_h_m"], k * unit) if axis == "v" else (k * unit, grid["step_v_m"])
        poses = grid_poses(n_h, n_s, step_h, step_v).reshape(-1, 4, 4)
        im = image_aperture(adc[sel], poses[sel], radar, grid=g)
        i = np.unravel_index(int(im.magnitude.argmax()), im.magnitude.shape)
        out.append({"factor": float(k), "step_m": float(k * unit), "peak": round(float(im.magnitude.max()), 2),
                    "range_m": round(float(g.ranges[i[0]]), 3), "azimuth_deg": round(float(np.degrees(g.azimuths[i[1]])), 2),
                    "elevation_deg": round(float(np.degrees(g.elevations[i[2]])), 2)})
    return out
