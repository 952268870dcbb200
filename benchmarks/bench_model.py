"""Speed and size of the MilliPCD network: parameters, checkpoint size (with Adam state), inference
seconds per sample, training seconds per step (batch 16, including the EMD approximation) and the EMD
approximation's own cost, for the surface, paper and small presets, on CPU and on CUDA when present.

Targets on the 2-core CPU: inference <= 0.1 s per sample, a training step at batch 16 <= 3 s.

The choices in ``millipcd/model/ops.py`` rest on figures measured by hand on the 2-core machine (not by this
script; machine load as it was then):

- dense ranking's block (``_RANK_BLOCK_ELEMENTS``, 4 MB of float32): both nearest-neighbour directions at
  16 x 2048 x 2048, one thread, process CPU time: the matrix in one piece 510 ms, 4 MB blocks 285 ms, 16 MB
  blocks 345 ms;
- k-d tree against dense ranking: both Chamfer directions at 16 x 2048 x 2048, one thread, 78 against
  364 ms of process CPU time; where it starts (``_KDTREE_MIN_PAIRS``), 2 threads, batch 16, nearest + 16 nearest:
  2048 x 2048 points 153 against 254 ms, 1024 x 1024 77 against 76 ms, 512 x 512 41 against 35 ms;
- farthest point sampling on one [B, N] tensor per coordinate: 0.1 s for 512 of 16 x 1024 points, 12 s on
  [B, N, 3] on the loaded machine;
- gather in blocks only on one thread: a paper-preset step at 2 threads and load 3 took 26 s in blocks,
  12 s in one piece, 5 s on one thread in blocks.

Prints figures and the machine; the last line is one JSON object of all figures. Freed memory is kept
for reuse as ``millipcd train`` does (:mod:`millipcd.heap`); ``--system-malloc`` measures without.

    .venv/bin/python benchmarks/bench_model.py [--presets paper small] [--batch 16] [--repeats 3]
        [--data DIR] [--weights CKPT] [--threads N] [--system-malloc]

``--data`` takes the batch from a patch dataset and ``--weights`` a trained network (its own config, which
may differ from the preset's in fields such as the number of children): the EMD's optimal
matching costs several times more on real geometry than between Gaussian blobs, and less once the
network's output has the room's shape than from a fresh network.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import torch

from millipcd.data import PatchDataset
from millipcd.heap import retain_freed_memory
from millipcd.losses import LossWeights, emd_approx, total_loss
from millipcd.model import MilliPCD, ModelConfig, preset, read_checkpoint, save_checkpoint


def _sync(device):
    if device.type == "cuda":
        torch.cuda.synchronize(device)


CPU_SECONDS: dict[int, float] = {}


def _timed(fn, device, repeats: int) -> float:
    """Median wall seconds of ``fn()`` over ``repeats`` runs after one warm-up run; the median process
    CPU seconds (all threads) go to ``CPU_SECONDS[id(fn)]`` — on a shared machine the wall time includes
    waiting for other users' processes, CPU time does not."""
    fn()
    _sync(device)
    times, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        _sync(device)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    CPU_SECONDS[id(fn)] = sorted(cpu)[len(cpu) // 2]
    return sorted(times)[len(times) // 2]


def _batch(cfg, batch: int, data, device):
    """``(input [batch, N_in, 3], gt [batch, N_out, 3])``: Gaussian clouds, or with ``data`` the first
    training patches of that dataset as training sees them (augmented, network frame applied in forward).
    Real geometry matters for the EMD: its optimal matching is several times slower on a room patch than
    between two Gaussian blobs."""
    if data is None:
        return (torch.randn(batch, cfg.input_points, 3, device=device),
                torch.randn(batch, cfg.output_points, 3, device=device))
    ds = PatchDataset(data, "train", augment=True, seed=0)
    if (ds.input_points, ds.output_points) != (cfg.input_points, cfg.output_points) or len(ds) < batch:
        raise ValueError(f"{Path(data) / 'dataset.json'}: need {batch} training patches of {cfg.input_points} -> "
                         f"{cfg.output_points} points, it has {len(ds)} of {ds.input_points} -> {ds.output_points}")
    items = [ds[i] for i in range(batch)]
    return (torch.stack([it["input"] for it in items]).to(device), torch.stack([it["gt"] for it in items]).to(device))


def bench_preset(name: str, device: torch.device, batch: int, repeats: int, emd_points: int, data=None,
                 weights=None) -> dict:
    torch.manual_seed(0)
    if weights is None:
        model = MilliPCD(preset(name)).to(device)
    else:   # a trained network: its output is no longer a blob, which the EMD matches faster
        state = read_checkpoint(weights, device)
        cfg = ModelConfig.from_dict(state["model_config"])
        if cfg.decoder != preset(name).decoder:
            raise ValueError(f"{weights}: a {cfg.decoder}-decoder checkpoint, not the {name} preset's")
        model = MilliPCD(cfg).to(device)   # the checkpoint's own settings (e.g. the shipped far children)
        model.load_state_dict(state["model"])
    cfg = model.config
    x, gt = _batch(cfg, batch, data, device)
    inten = torch.rand(x.shape[:2], device=device) + 0.5     # read by models with use_intensity
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    loss_weights = LossWeights(emd_points=emd_points)

    def step():
        parts = total_loss(model(x, inten), x, gt, loss_weights, torch.Generator().manual_seed(0), model.config)
        opt.zero_grad(set_to_none=True)
        parts["total"].backward()
        opt.step()

    model.train()
    train_s = _timed(step, device, repeats)
    train_cpu = CPU_SECONDS[id(step)]
    with tempfile.TemporaryDirectory() as tmp:  # after a step, so the Adam moments exist
        path = Path(tmp) / "ckpt.pt"
        save_checkpoint(path, model, optimizer=opt.state_dict())
        ckpt_mb = path.stat().st_size / 1e6
    model.eval()
    def infer():   # what reconstruct runs (the local decoder: the confident points' children)
        model.reconstruct(x, intensity=inten)

    infer_s = _timed(infer, device, repeats) / batch
    infer_cpu = CPU_SECONDS[id(infer)] / batch
    with torch.no_grad():   # the EMD alone on what the network gives for this batch
        dense = model(x, inten)["dense"]
    emd_s = {m: _timed(lambda: emd_approx(dense, gt, m, torch.Generator().manual_seed(0)), device, repeats)
             for m in (256, 512)}
    return {"parameters": sum(p.numel() for p in model.parameters()), "checkpoint_mb": round(ckpt_mb, 2),
            "inference_s_per_sample": round(infer_s, 4), "train_s_per_step": round(train_s, 3),
            "inference_cpu_s_per_sample": round(infer_cpu, 4), "train_cpu_s_per_step": round(train_cpu, 3),
            "emd256_s_per_batch": round(emd_s[256], 3), "emd512_s_per_batch": round(emd_s[512], 3),
            "batch": batch, "emd_points": emd_points, "data": None if data is None else str(data),
            "weights": None if weights is None else str(weights)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="+", default=["surface", "paper", "small"])
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--emd-points", type=int, default=512)
    ap.add_argument("--no-cuda", action="store_true")
    ap.add_argument("--data", help="a patch dataset whose first training patches are the batch "
                                   "(default: Gaussian clouds; only presets of its point counts)")
    ap.add_argument("--weights", help="start from this checkpoint (default: a fresh network; only its preset)")
    ap.add_argument("--threads", type=int, help="torch CPU threads (default: torch's choice)")
    ap.add_argument("--system-malloc", action="store_true",
                    help="leave malloc as it is (millipcd train keeps freed memory: millipcd.heap)")
    args = ap.parse_args()
    retained = False if args.system_malloc else retain_freed_memory()
    if args.threads:
        torch.set_num_threads(args.threads)

    devices = [torch.device("cpu")]
    if torch.cuda.is_available() and not args.no_cuda:
        devices.append(torch.device("cuda"))
    machine = {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
               "cpu_count": os.cpu_count(), "torch_threads": torch.get_num_threads(), "torch": torch.__version__,
               "load_average_1min": os.getloadavg()[0], "retain_freed_memory": retained,
               "cuda": torch.cuda.get_device_name(0) if len(devices) > 1 else None}
    print("machine:", json.dumps(machine))
    figures = {"machine": machine}
    for device in devices:
        for name in args.presets:
            try:
                r = bench_preset(name, device, args.batch, args.repeats, args.emd_points, args.data, args.weights)
            except ValueError as e:   # a dataset or checkpoint of another preset
                print(f"{name:6s} {device.type:4s} skipped: {e}")
                continue
            figures[f"{name}_{device.type}"] = r
            print(f"{name:6s} {device.type:4s} params {r['parameters'] / 1e6:.2f} M, checkpoint {r['checkpoint_mb']:.1f} MB, "
                  f"inference {r['inference_s_per_sample'] * 1e3:.1f} ms/sample ({r['inference_cpu_s_per_sample'] * 1e3:.1f} CPU-ms), "
                  f"train step {r['train_s_per_step']:.2f} s ({r['train_cpu_s_per_step']:.2f} CPU-s) "
                  f"(batch {r['batch']}, EMD on {r['emd_points']} pts; EMD alone: 256 pts {r['emd256_s_per_batch']:.2f} s, "
                  f"512 pts {r['emd512_s_per_batch']:.2f} s per batch)")
    figures["load_average_1min_end"] = os.getloadavg()[0]
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
