"""Fingerprint of what the networks compute, to show a refactor of millipcd.model changes no output.

- the shipped weights (or ``--weights``) on a fixed seeded input: the dense points ``reconstruct`` returns;
- a freshly built network of every preset (seeded init) on a fixed input: its forward output;
- a tiny training run of the ``small`` (paper decoder) and ``surface`` (local decoder) presets on a toy
  dataset: the training losses of every epoch.

``--save REF.npz`` writes them, ``--compare REF.npz`` checks them bit for bit (exit status 1 on a
difference, naming it). Ends with one JSON line. CPU only, a minute or two on 2 cores::

    python benchmarks/model_outputs.py --save runs/ref.npz      # before the change
    python benchmarks/model_outputs.py --compare runs/ref.npz   # after it
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch


def _shipped(weights) -> dict:
    from millipcd.model import load_checkpoint

    model, cfg = load_checkpoint(weights)
    rng = np.random.default_rng(0)
    pts = rng.uniform([-4, -4, -1.5], [4, 4, 1.5], (2, cfg.input_points, 3)).astype(np.float32)
    inten = rng.lognormal(0, 1, (2, cfg.input_points)).astype(np.float32)
    dense = model.reconstruct(pts, intensity=inten)
    return {f"shipped/dense{b}": np.asarray(d) for b, d in enumerate(dense)}


def _fresh() -> dict:
    from millipcd.model import PRESETS, MilliPCD

    out = {}
    for name, cfg in PRESETS.items():
        torch.manual_seed(0)
        model = MilliPCD(cfg).eval()
        g = torch.Generator().manual_seed(1)
        x = torch.rand(1, cfg.input_points, 3, generator=g) * 4 - 2
        inten = torch.rand(1, cfg.input_points, generator=g) + 0.5
        with torch.no_grad():
            res = model(x, inten)
        for key in ("dense", "seeds", "score", "children"):
            if res.get(key) is not None:
                out[f"fresh/{name}/{key}"] = res[key].numpy()
    return out


def _training(tmp: Path) -> dict:
    from millipcd.data import write_toy_dataset
    from millipcd.train import train

    out = {}
    data = write_toy_dataset(tmp / "ds", n_train=4, n_val=2, input_points=64, output_points=128, seed=3)
    runs = {"small": {}, "surface": {"model_options": {"score_edge_channels": [16, 16], "score_embed": 32,
                                                        "score_head": [16], "up_channels": 32, "children": 4}}}
    for name, extra in runs.items():
        train(data, tmp / name, preset=name, epochs=2, batch_size=2, emd_points=64, val_every=1, progress=False,
              **extra)
        rows = [json.loads(line) for line in (tmp / name / "metrics.jsonl").read_text().splitlines()]
        for r in rows:
            for k, v in sorted((r.get("train") or {}).items()):
                out[f"train/{name}/epoch{r['epoch']}/{k}"] = np.float64(v)
            if "val_l1_chamfer" in r:
                out[f"train/{name}/epoch{r['epoch']}/val_l1_chamfer"] = np.float64(r["val_l1_chamfer"])
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--weights", default=None, help="checkpoint (default: the shipped weights)")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--save", metavar="REF.npz")
    g.add_argument("--compare", metavar="REF.npz")
    args = p.parse_args(argv)
    torch.set_num_threads(1)   # the same reduction order on every run
    from millipcd.weights import default_checkpoint

    with tempfile.TemporaryDirectory() as tmp:
        got = {**_shipped(args.weights or default_checkpoint()), **_fresh(), **_training(Path(tmp))}
    if args.save:
        np.savez(args.save, **got)
        print(json.dumps({"saved": args.save, "arrays": len(got)}))
        return 0
    ref = dict(np.load(args.compare))
    differ = sorted(k for k in set(ref) | set(got)
                    if k not in ref or k not in got or ref[k].shape != got[k].shape
                    or not np.array_equal(ref[k], got[k]))
    for k in differ:
        print(f"differs: {k}", file=sys.stderr)
    print(json.dumps({"compared": len(ref), "identical": not differ, "differ": differ}))
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
