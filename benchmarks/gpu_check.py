"""CPU and GPU side by side: simulation frames/s, imaging frames/s, inference s/patch, a training step.

Each figure is measured on the CPU and, when torch sees a CUDA device, on the GPU; without one the GPU
rows print ``absent``. The simulation runs in a child process per device (Mitsuba's variant is fixed per
process: ``MILLIPCD_SIM_DEVICE``, ``sim.device``); both simulate the same scan (``small_office``, seed 0),
and the GPU's ADC is compared with the CPU's (relative difference; float32 rounding of the synthesis and
Dr.Jit's sums in another order, so ~1e-3 of the signal at most). Sized to finish in under 8 minutes on
one GPU (``--quick``: a few seconds of everything, what the test runs). Last line: one JSON object.

    benchmarks/gpu_check.sh [--quick]        (= .venv/bin/python benchmarks/gpu_check.py)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def sim_child(device: str, seconds: float, out: str) -> dict:
    """In a child process whose MILLIPCD_SIM_DEVICE is ``device``: simulate, return figures (+ the ADC file)."""
    import scenes
    from sim.device import set_mitsuba_variant, torch_device
    from sim.simulate import SimConfig, simulate

    variant = set_mitsuba_variant()
    with tempfile.TemporaryDirectory() as tmp:
        scenes.builtin("small_office").save(Path(tmp) / "room", preview=False)
        simulate(Path(tmp) / "room", Path(tmp) / "warm.capture.h5", SimConfig(seconds=0.2), progress=False)
        r = simulate(Path(tmp) / "room", Path(tmp) / "scan.capture.h5", SimConfig(seconds=seconds), progress=False)
        from millipcd.capture import Capture

        with Capture(Path(tmp) / "scan.capture.h5") as cap:
            np.save(out, np.asarray(cap.adc))
    return {"frames_per_s": r["frames_per_s"], "frames_per_cpu_s": r["frames_per_cpu_s"], "frames": r["frames"],
            "mitsuba_variant": variant, "torch_device": str(torch_device())}


def sim_figures(device: str, seconds: float, tmp: Path) -> dict:
    adc = tmp / f"adc_{device}.npy"
    env = {**os.environ, "MILLIPCD_SIM_DEVICE": device,
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)}
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); import gpu_check; "
            "print('RESULT', json.dumps(gpu_check.sim_child(sys.argv[2], float(sys.argv[3]), sys.argv[4])))")
    p = subprocess.run([sys.executable, "-c", code, str(ROOT / "benchmarks"), device, str(seconds), str(adc)],
                       env=env, capture_output=True, text=True)
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
    if p.returncode != 0 or not lines:
        raise RuntimeError(f"simulation on {device} failed: {p.stderr.strip()[-1500:]}")
    return {**json.loads(lines[-1][7:]), "adc": str(adc)}


def imaging_figures(device: str, frames: int) -> dict:
    import torch

    from millipcd.imaging import Backprojector, ImagingConfig
    from millipcd.radar import IWR6843ISK
    from millipcd.testing.synthetic import box_room_reflectors, look_at, point_target_adc

    radar, cfg = IWR6843ISK, ImagingConfig()
    targets = box_room_reflectors((5.0, 4.0, 3.0), spacing=0.4, seed=0)
    poses = np.stack([look_at([0.5 + 0.05 * i, 2.0, 1.3], [5.0, 2.0 + 0.05 * i, 1.3]) for i in range(8)])
    base = point_target_adc(radar, targets, poses, noise_std=1e-4, seed=0)
    adc = np.concatenate([base] * int(np.ceil(frames / len(base))))[:frames]
    bp = Backprojector(radar, cfg, device=device)
    bp.image(adc[:2])
    t0 = time.perf_counter()
    for a in range(0, frames, cfg.chunk_frames):
        mag, snr = bp.image(adc[a:a + cfg.chunk_frames])
        bp.detect(mag, snr)
    if device == "cuda":
        torch.cuda.synchronize()
    return {"frames_per_s": round(frames / (time.perf_counter() - t0), 2), "frames": frames}


def model_figures(device: str, preset: str, batch: int, repeats: int, emd_points: int) -> dict:
    import torch
    from bench_model import bench_preset

    r = bench_preset(preset, torch.device(device), batch, repeats, emd_points)
    return {"preset": preset, "batch": batch, "inference_s_per_patch": r["inference_s_per_sample"],
            "train_s_per_step": r["train_s_per_step"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="seconds of each (the test's mode)")
    args = ap.parse_args()
    import torch

    q = args.quick
    sim_s, img_frames = (0.4, 16) if q else (6.0, 750)
    preset, batch, repeats = ("small", 2, 1) if q else ("surface", 8, 3)
    devices = ["cpu", "cuda"]
    have = {"cpu": True, "cuda": torch.cuda.is_available()}
    info = machine()
    print("machine:", json.dumps(info))
    fig = {"machine": info, "quick": q, "load_avg_1min": os.getloadavg()[0]}
    t_start = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        for name, fn in (("sim", lambda d: sim_figures(d, sim_s, Path(tmp))),
                         ("imaging", lambda d: imaging_figures(d, img_frames)),
                         ("model", lambda d: model_figures(d, preset, batch, repeats, 256))):
            fig[name] = {d: fn(d) if have[d] else None for d in devices}
        if have["cuda"]:
            a, b = (np.load(fig["sim"][d]["adc"]) for d in devices)
            fig["sim"]["gpu_vs_cpu_adc_relative_difference"] = float(np.linalg.norm(a - b) / np.linalg.norm(a))
        for d in devices:
            if fig["sim"][d]:
                fig["sim"][d].pop("adc")
    fig["wall_s"] = round(time.time() - t_start, 1)

    def row(what, key, unit, fmt):
        vals = [fmt.format(fig[what][d][key]) if fig[what][d] else "absent" for d in devices]
        print(f"{what + ' ' + unit:34s} {vals[0]:>14s} {vals[1]:>14s}")

    print(f"{'':34s} {'cpu':>14s} {'cuda':>14s}" + ("" if have["cuda"] else "   (no CUDA device: GPU rows absent)"))
    row("sim", "frames_per_s", "frames/s (small_office)", "{:.1f}")
    row("imaging", "frames_per_s", "frames/s (backprojection)", "{:.1f}")
    row("model", "inference_s_per_patch", f"inference s/patch ({preset})", "{:.4f}")
    row("model", "train_s_per_step", f"train step s (batch {batch})", "{:.3f}")
    if have["cuda"]:
        print(f"sim ADC, GPU against CPU: relative difference {fig['sim']['gpu_vs_cpu_adc_relative_difference']:.2e}")
    print(json.dumps(fig))


if __name__ == "__main__":
    main()
