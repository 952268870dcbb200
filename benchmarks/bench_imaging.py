"""Backprojection throughput for a 750-frame IWR6843ISK capture at the default imaging grid.

Prints frames/s and voxel-channel updates/s of (a) the Backprojector core (range FFT + sparse
backprojection + detection: ``image_detect``, what the pipeline runs; and the float64 image + ``detect``
beside it, with the CPU seconds of both) on frames in memory, (b) ``image_capture`` end to end from a capture file
(HDF5 reads, detection, world transform), and (c) a straightforward NumPy implementation of Algorithm 1
(millipcd.testing.reference_imaging) on a subset of the same frames; then the ratio. Last line: JSON figures.

    .venv/bin/python benchmarks/bench_imaging.py [--frames 750] [--device cpu]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402

from millipcd.imaging import Backprojector, ImagingConfig, image_capture  # noqa: E402
from millipcd.testing.reference_imaging import backproject_reference  # noqa: E402
from millipcd.radar import IWR6843ISK  # noqa: E402
from millipcd.testing.synthetic import box_room_reflectors, look_at, point_target_adc  # noqa: E402

warnings.filterwarnings("ignore")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=750)
    ap.add_argument("--reference-frames", type=int, default=5)
    ap.add_argument("--device", default="cpu")
    args = ap.parse_args()

    radar, cfg = IWR6843ISK, ImagingConfig()
    print("machine:", json.dumps(machine()))
    # 32 distinct frames of a box room seen from a short path, tiled to the requested length.
    targets = box_room_reflectors((5.0, 4.0, 3.0), spacing=0.4, seed=0)
    poses = np.stack([look_at([0.5 + 0.05 * i, 2.0, 1.3], [5.0, 2.0 + 0.05 * i, 1.3]) for i in range(32)])
    base = point_target_adc(radar, targets, poses, noise_std=1e-4, seed=0)
    reps = int(np.ceil(args.frames / len(base)))
    adc = np.concatenate([base] * reps)[: args.frames]
    all_poses = np.concatenate([poses] * reps)[: args.frames]
    bp = Backprojector(radar, cfg, device=args.device)
    vox_ch = bp.grid.size * radar.num_virtual
    print(f"grid {bp.grid.shape} = {bp.grid.size} voxels x {radar.num_virtual} channels, "
          f"{radar.num_loops} loops x {radar.num_samples} samples per chirp, {args.frames} frames")

    # (a) core, in memory: image_detect (float32, float64 at the decisions), then the float64 image
    bp.image_detect(adc[:4])  # warm-up
    bp.image(adc[:4], exact=True)
    t0, c0 = time.perf_counter(), time.process_time()
    n_points = 0
    for a in range(0, args.frames, cfg.chunk_frames):
        n_points += int(bp.image_detect(adc[a:a + cfg.chunk_frames])[2].sum())
    if args.device.startswith("cuda"):
        torch.cuda.synchronize()
    core_s, core_cpu = time.perf_counter() - t0, time.process_time() - c0
    t0, c0 = time.perf_counter(), time.process_time()
    n64 = 0
    for a in range(0, args.frames, cfg.chunk_frames):
        n64 += int(bp.detect(*bp.image(adc[a:a + cfg.chunk_frames], exact=True)).sum())
    if args.device.startswith("cuda"):
        torch.cuda.synchronize()
    f64_s, f64_cpu = time.perf_counter() - t0, time.process_time() - c0

    # (b) end to end from a file
    from millipcd.capture import CaptureWriter

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.capture.h5"
        with CaptureWriter(path, radar=radar, source="synthetic") as w:
            for i in range(args.frames):
                w.append(adc[i], i * radar.frame_period, all_poses[i])
        t0 = time.perf_counter()
        cloud = image_capture(path, device=args.device, progress=False)
        e2e_s = time.perf_counter() - t0

    # (c) NumPy Algorithm 1
    t0 = time.perf_counter()
    for i in range(args.reference_frames):
        backproject_reference(adc[i], radar, cfg)
    ref_s = (time.perf_counter() - t0) / args.reference_frames

    fig = {
        "frames": args.frames, "voxels": bp.grid.size, "channels": radar.num_virtual,
        "core_frames_per_s": round(args.frames / core_s, 1),
        "core_voxel_channel_updates_per_s": round(args.frames * vox_ch / core_s),
        "core_cpu_ms_per_frame": round(1e3 * core_cpu / args.frames, 2),
        "float64_frames_per_s": round(args.frames / f64_s, 1),
        "float64_cpu_ms_per_frame": round(1e3 * f64_cpu / args.frames, 2),
        "core_points": n_points, "float64_points": n64,
        "end_to_end_frames_per_s": round(args.frames / e2e_s, 1),
        "numpy_reference_frames_per_s": round(1 / ref_s, 2),
        "speedup_core_vs_numpy": round((args.frames / core_s) * ref_s, 1),
        "points": len(cloud), "device": args.device,
    }
    print(f"backprojection core:    {fig['core_frames_per_s']:8.1f} frames/s "
          f"({fig['core_voxel_channel_updates_per_s'] / 1e6:.0f} M voxel-channel updates/s), "
          f"{fig['core_cpu_ms_per_frame']} CPU-ms/frame, {n_points} points")
    print(f"float64 image + detect: {fig['float64_frames_per_s']:8.1f} frames/s, "
          f"{fig['float64_cpu_ms_per_frame']} CPU-ms/frame, {n64} points")
    print(f"image_capture (file):   {fig['end_to_end_frames_per_s']:8.1f} frames/s, {len(cloud)} points")
    print(f"NumPy Algorithm 1:      {fig['numpy_reference_frames_per_s']:8.2f} frames/s")
    print(f"speed-up core / NumPy:  {fig['speedup_core_vs_numpy']:8.1f} x")
    print(json.dumps(fig))


if __name__ == "__main__":
    main()
