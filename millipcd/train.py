"""Training of the MilliPCD network (paper Section 5.2): Adam, step-decayed learning rate, validation
L1-Chamfer, checkpoints that resume exactly, fine-tuning from a checkpoint, DDP under ``torchrun``.

``train(data_dir, run_dir, preset="small", epochs=..., ...)`` is the API; ``millipcd train`` wraps it.
A run directory holds ``last.pt``, ``best.pt`` (highest validation F@0.2 m, or lowest validation L1-Chamfer
with ``select_by="l1_chamfer"``), ``metrics.jsonl`` (one JSON object per epoch: training losses, and at each
validation the L1-Chamfer and precision / recall / F at 0.2 m of validation patches and of up to 32
training patches) and ``loss_curve.png`` (losses, and F@0.2 of both by epoch).

Exact resume: every random draw is a function of the seed and the position in training — model init
(seed), the epoch's sample order (seed, epoch), augmentation (seed, epoch, index), EMD subsamples
(seed, step, rank) — so a run resumed from ``last.pt`` at an epoch boundary takes the same steps as an
uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from millipcd.data import PatchDataset, manifest_hash
from millipcd.losses import LossWeights, l1_chamfer, total_loss
from millipcd.metrics import precision_recall_f
from millipcd.model import MilliPCD, preset as model_preset, read_checkpoint, save_checkpoint
from millipcd.model.network import ModelConfig

DEFAULT_EPOCHS = {"paper": 700, "small": 100, "surface": 30}
FREEZABLE = ("score", "extractor", "seed")


@dataclass
class TrainConfig:
    """Training settings (stored in checkpoints; a resumed run reuses them)."""

    preset: str = "small"
    epochs: int = 100
    batch_size: int = 16                 # per process under DDP
    lr: float = 1e-4
    lr_step_epochs: int = 100            # learning rate x lr_gamma every lr_step_epochs epochs
    lr_gamma: float = 0.5
    alpha: float = 1.0
    beta: float = 0.5
    emd_points: int = 512
    score_target: str = "exp"
    use_score: bool = True               # False: the ablation without the score predictor
    val_every: int = 5
    seed: int = 0
    augment: bool = True
    max_translation: float = 0.2         # [m]
    freeze: tuple = ()                   # subset of FREEZABLE, for fine-tuning
    init: str | None = None              # checkpoint whose weights start the run
    num_workers: int = 0
    model_options: dict = field(default_factory=dict)   # ModelConfig fields over the preset's
    select_by: str = "f"                 # best.pt by "f" (validation F@0.2 m, higher) or "l1_chamfer" (lower)

    def __post_init__(self):
        if self.select_by not in ("f", "l1_chamfer"):
            raise ValueError(f"select_by must be 'f' or 'l1_chamfer', got {self.select_by!r}")


def _derived_seed(*parts: int) -> int:
    """A 63-bit seed from integers (numpy SeedSequence mixing)."""
    return int(np.random.SeedSequence(list(parts)).generate_state(2, np.uint64)[0] >> np.uint64(1))


def _dist_info() -> tuple[int, int, int]:
    """``(world_size, rank, local_rank)`` from the torchrun environment (1, 0, 0 when not distributed)."""
    return (int(os.environ.get("WORLD_SIZE", 1)), int(os.environ.get("RANK", 0)),
            int(os.environ.get("LOCAL_RANK", 0)))


def _epoch_batches(n: int, batch_size: int, seed: int, epoch: int, world: int, rank: int) -> list[list[int]]:
    """This process's batches of sample indices for one epoch: a seeded permutation, cut to a multiple of
    the world size and dealt round-robin, so that every process takes the same number of steps."""
    perm = torch.randperm(n, generator=torch.Generator().manual_seed(_derived_seed(seed, epoch))).tolist()
    mine = perm[: (n // world) * world][rank::world]
    return [mine[i:i + batch_size] for i in range(0, len(mine), batch_size)]


def _loader(ds: PatchDataset, batches, num_workers: int):
    return torch.utils.data.DataLoader(ds, batch_sampler=batches, num_workers=num_workers)


F_THRESHOLD = 0.2   # [m] of the F-score that validation reports and selects by


@torch.no_grad()
def evaluate_l1_chamfer(model: MilliPCD, ds: PatchDataset, batch_size: int, device) -> float:
    """Mean L1-Chamfer [m] of the model's dense output over all patches of ``ds`` (eval mode)."""
    return evaluate_patches(model, ds, batch_size, device)["l1_chamfer"]


@torch.no_grad()
def evaluate_patches(model: MilliPCD, ds: PatchDataset, batch_size: int, device, limit: int | None = None) -> dict:
    """Means over the first ``limit`` (default all) patches of ``ds``, eval mode: ``l1_chamfer`` [m] of the
    fixed-size dense output, and ``precision``, ``recall``, ``f`` at F_THRESHOLD of what
    ``model.reconstruct`` returns (for the local decoder: the children of the confident points)."""
    was = model.training
    model.eval()
    n = len(ds) if limit is None else min(limit, len(ds))
    sums, count = {"l1_chamfer": 0.0, "precision": 0.0, "recall": 0.0, "f": 0.0}, 0
    for batch in _loader(ds, [list(range(i, min(i + batch_size, n))) for i in range(0, n, batch_size)], 0):
        x, gt, inten = batch["input"].to(device), batch["gt"].to(device), batch["intensity"].to(device)
        sums["l1_chamfer"] += l1_chamfer(model(x, inten)["dense"], gt).sum().item()
        for pred, g in zip(model.reconstruct(x, intensity=inten), gt):
            prf = precision_recall_f(pred.cpu().numpy(), g.cpu().numpy(), F_THRESHOLD)
            for key, v in zip(("precision", "recall", "f"), prf):
                sums[key] += v
        count += len(x)
    model.train(was)
    return {k: v / max(count, 1) for k, v in sums.items()}


def _validation_row(model, val_ds, train_eval_ds, batch_size, device) -> dict:
    """The validation entries of a metrics row: ``val_l1_chamfer``, ``val_precision/recall/f`` and the same
    ``train_...`` on up to 32 unaugmented training patches (the fit, for the learning curves)."""
    row = {f"val_{k}": v for k, v in evaluate_patches(model, val_ds, batch_size, device).items()}
    row.update({f"train_{k}": v for k, v in evaluate_patches(model, train_eval_ds, batch_size, device, 32).items()})
    return row


def _better(cfg, row: dict, best: float) -> tuple[bool, float]:
    """Whether this validation beats ``best`` (a score where higher is better), and its score."""
    score = row["val_f"] if cfg.select_by == "f" else -row["val_l1_chamfer"]
    return score > best, score


def _apply_freeze(model: MilliPCD, freeze) -> None:
    for name in freeze:
        if name not in FREEZABLE:
            raise ValueError(f"cannot freeze {name!r} (choose from {list(FREEZABLE)})")
        part = getattr(model, name)
        if part is None:
            raise ValueError(f"cannot freeze {name!r}: this model has no score predictor")
        for p in part.parameters():
            p.requires_grad_(False)


def _set_train_mode(model: MilliPCD, freeze) -> None:
    """Train mode, except frozen blocks stay in eval mode (their BatchNorm statistics stay fixed)."""
    model.train()
    for name in freeze:
        getattr(model, name).eval()


def _plot_curves(metrics: list[dict], path: Path) -> None:
    """Training losses and validation L1-Chamfer per epoch (log scale). Every epoch is a marker, so a run
    of one epoch shows its values; non-positive values (a zero loss term) are left out of the log axis."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax_f) = plt.subplots(1, 2, figsize=(11, 4.2))
    tr = [m for m in metrics if "train" in m]
    drawn = 0
    for key in (tr[-1]["train"] if tr else {}):
        pts = [(m["epoch"], m["train"][key]) for m in tr if key in m["train"] and m["train"][key] > 0]
        if pts:
            ax.plot(*zip(*pts), marker="o", ms=3, lw=1.2, label=f"train {key}")
            drawn += 1
    va = [(m["epoch"], m["val_l1_chamfer"]) for m in metrics if m.get("val_l1_chamfer", 0) > 0]
    if va:
        ax.plot(*zip(*va), "k", marker="s", ms=4, lw=1.2, label="val L1-Chamfer [m]")
        drawn += 1
    if drawn:
        ax.set_yscale("log")
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no epoch finished yet", ha="center", va="center", transform=ax.transAxes)
    for key, style, label in (("val_f", "o-", "validation"), ("train_f", "s--", "training patches (unaugmented)")):
        rows = [(m["epoch"], m[key]) for m in metrics if key in m]
        if rows:
            ax_f.plot(*zip(*rows), style, ms=4, lw=1.2, label=label)
    ax_f.set_ylabel(f"F-score at {F_THRESHOLD:g} m (higher is better)")
    ax_f.set_ylim(0, 1)
    ax_f.legend(fontsize=8, loc="lower right")
    epochs = [m["epoch"] for m in metrics]
    for a in (ax, ax_f):
        if epochs and min(epochs) == max(epochs):
            a.set_xlim(min(epochs) - 1, max(epochs) + 1)   # one epoch: a visible range around it
        a.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        a.set_xlabel("epoch")
        a.grid(True, which="major", lw=0.3, alpha=0.6)
    ax.set_ylabel("loss (train) / L1-Chamfer [m] (val)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _read_metrics(path: Path, up_to_epoch: int) -> list[dict]:
    """Metrics lines of epochs <= up_to_epoch (a crash after the last checkpoint may have written more)."""
    if not path.exists():
        return []
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return [r for r in rows if r["epoch"] <= up_to_epoch]


def train(data_dir, run_dir, preset: str = "small", epochs: int | None = None, batch_size: int | None = None,
          device: str = "cpu", resume: bool = False, init=None, freeze=(), progress: bool = True,
          **options) -> dict:
    """Train (or resume) a run; returns a summary dict (``run_dir``, ``epoch``, ``best_epoch`` and that
    epoch's ``best_val_l1_chamfer`` and ``best_val_f``, ``final_val_l1_chamfer``, ``final_val_f``, ``last``,
    ``best``).

    ``data_dir``: a patch dataset (docs/CONTRACTS.md); may be None on resume (the stored one is used).
    ``epochs``: total epochs of the run (default 700 for ``paper``, 100 for ``small``); on resume a larger
    value extends the run. ``init``: checkpoint to start from (fine-tuning; its model config is used);
    ``freeze``: blocks of ``init`` kept fixed (``score``, ``extractor``, ``seed``). ``options``: other
    :class:`TrainConfig` fields (``lr``, ``alpha``, ``beta``, ``emd_points``, ``val_every``, ``seed``, ...).
    Under ``torchrun`` (WORLD_SIZE > 1) trains with DistributedDataParallel (gloo on CPU, NCCL on CUDA);
    only rank 0 writes the run directory. ``millipcd train`` also keeps freed memory in its process
    (:func:`millipcd.heap.retain_freed_memory`: 7-10 % of a paper-preset step on CPU); this function leaves
    the process's malloc alone.
    """
    if str(device).startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device {device!r}: CUDA is not available on this machine")
    world, rank, local_rank = _dist_info()
    own_group = False
    if world > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group("nccl" if str(device).startswith("cuda") else "gloo")
        own_group = True
    if world > 1 and str(device).startswith("cuda"):
        device = f"cuda:{local_rank}"
    device = torch.device(device)
    run_dir = Path(run_dir)
    last_path, best_path, metrics_path = run_dir / "last.pt", run_dir / "best.pt", run_dir / "metrics.jsonl"

    if resume:
        state = read_checkpoint(last_path)
        cfg = TrainConfig(**{**state["train_config"], "freeze": tuple(state["train_config"]["freeze"])})
        if epochs is not None:
            cfg.epochs = epochs
        data_dir = Path(data_dir or state["data_dir"])
        if manifest_hash(data_dir) != state["dataset_hash"]:
            raise ValueError(f"{data_dir / 'dataset.json'}: differs from the dataset {last_path} was trained on")
        model_cfg = ModelConfig.from_dict(state["model_config"])
    else:
        if last_path.exists() or best_path.exists():  # every rank: one raising alone leaves the others hanging
            raise FileExistsError(f"{run_dir}: already holds a run (use resume to continue it)")
        cfg = TrainConfig(preset=preset, epochs=epochs or DEFAULT_EPOCHS.get(preset, 100),
                          freeze=tuple(freeze), init=None if init is None else str(init), **options)
        if batch_size is not None:
            cfg.batch_size = batch_size
        data_dir = Path(data_dir)
        state = None
    if cfg.freeze and not (cfg.init or resume):
        raise ValueError("freeze needs init (a pretrained checkpoint to keep fixed)")

    train_ds = PatchDataset(data_dir, "train", cfg.augment, cfg.seed, cfg.max_translation)
    val_ds = PatchDataset(data_dir, "val")
    train_eval_ds = PatchDataset(data_dir, "train")   # unaugmented: the fit, for the learning curves
    validated_on = "val"
    if len(val_ds) == 0:  # no validation split: report the fit of the (unaugmented) training patches
        val_ds, validated_on = train_eval_ds, "train"
        if rank == 0 and progress:
            print(f"{data_dir / 'dataset.json'}: no validation patches; the val_ figures and best.pt are "
                  "judged on the training patches (validated_on: train)", file=sys.stderr)
    if len(train_ds) < world:
        raise ValueError(f"{data_dir / 'dataset.json'}: {len(train_ds)} training patches for {world} processes")

    torch.manual_seed(cfg.seed)
    if state is None and cfg.init:
        init_state = read_checkpoint(cfg.init)
        model_cfg = ModelConfig.from_dict(init_state["model_config"])
    elif state is None:
        try:
            model_cfg = model_preset(cfg.preset, **{**cfg.model_options, "input_points": train_ds.input_points,
                                     "output_points": train_ds.output_points, "use_score": cfg.use_score})
        except ValueError as e:
            raise ValueError(f"{data_dir / 'dataset.json'}: {e}") from None
    if (model_cfg.input_points, model_cfg.output_points) != (train_ds.input_points, train_ds.output_points):
        raise ValueError(f"{data_dir / 'dataset.json'}: {train_ds.input_points} -> {train_ds.output_points} points, "
                         f"the model takes {model_cfg.input_points} -> {model_cfg.output_points}")
    model = MilliPCD(model_cfg).to(device)
    if state is None and cfg.init:
        model.load_state_dict(init_state["model"])
    _apply_freeze(model, cfg.freeze)
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(params, lr=cfg.lr)
    scheduler = torch.optim.lr_scheduler.StepLR(optimizer, step_size=cfg.lr_step_epochs, gamma=cfg.lr_gamma)
    start_epoch, step, best_score, best_epoch = 0, 0, -float("inf"), -1
    best_val = {"l1_chamfer": float("inf"), "f": 0.0}
    if state is not None:
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        start_epoch, step = state["epoch"], state["global_step"]
        best_epoch = state["best_epoch"]
        best_val = {"l1_chamfer": state["best_val_l1_chamfer"], "f": state.get("best_val_f", 0.0)}
        best_score = best_val["f"] if cfg.select_by == "f" else -best_val["l1_chamfer"]
    net = model
    if world > 1:
        net = torch.nn.parallel.DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)
    weights = LossWeights(cfg.alpha, cfg.beta, cfg.emd_points, cfg.score_target)
    dataset_hash = manifest_hash(data_dir)

    def checkpoint(path: Path, epoch: int) -> None:
        save_checkpoint(path, model, optimizer=optimizer.state_dict(), scheduler=scheduler.state_dict(),
                        epoch=epoch, global_step=step, train_config=dataclasses.asdict(cfg),
                        data_dir=str(data_dir), dataset_hash=dataset_hash,
                        best_val_l1_chamfer=best_val["l1_chamfer"], best_val_f=best_val["f"],
                        best_epoch=best_epoch)

    metrics = []
    if rank == 0:
        run_dir.mkdir(parents=True, exist_ok=True)
        metrics = _read_metrics(metrics_path, start_epoch)
        metrics_path.write_text("".join(json.dumps(m) + "\n" for m in metrics))
        if state is None:  # epoch 0: the starting point of the curves
            metrics.append({"epoch": 0, "step": 0, **_validation_row(model, val_ds, train_eval_ds, cfg.batch_size, device)})
            with metrics_path.open("a") as f:
                f.write(json.dumps(metrics[-1]) + "\n")

    from tqdm import tqdm

    steps_per_epoch = len(_epoch_batches(len(train_ds), cfg.batch_size, cfg.seed, 0, world, rank))
    bar = tqdm(total=(cfg.epochs - start_epoch) * steps_per_epoch, disable=not progress or rank != 0,
               desc=f"train {run_dir.name}", unit="step", file=sys.stderr)
    val = None
    for epoch in range(start_epoch, cfg.epochs):
        _set_train_mode(model, cfg.freeze)
        train_ds.set_epoch(epoch)
        sums, n_samples, t0 = {}, 0, time.perf_counter()
        for batch in _loader(train_ds, _epoch_batches(len(train_ds), cfg.batch_size, cfg.seed, epoch, world, rank),
                             cfg.num_workers):
            x, gt = batch["input"].to(device), batch["gt"].to(device)
            gen = torch.Generator().manual_seed(_derived_seed(cfg.seed, step, rank))
            parts = total_loss(net(x, batch["intensity"].to(device)), x, gt, weights, gen, model_cfg)
            optimizer.zero_grad(set_to_none=True)
            parts["total"].backward()
            optimizer.step()
            step += 1
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + v.item() * len(x)
            n_samples += len(x)
            bar.update(1)
            bar.set_postfix(epoch=epoch + 1, loss=f"{parts['total'].item():.4f}",
                            samples_s=f"{n_samples / (time.perf_counter() - t0):.1f}")
        scheduler.step()
        if world > 1:  # epoch means over all processes
            t = torch.tensor([sums[k] for k in sorted(sums)] + [n_samples], dtype=torch.float64)
            torch.distributed.all_reduce(t)
            sums, n_samples = dict(zip(sorted(sums), t[:-1].tolist())), int(t[-1])
        elapsed = time.perf_counter() - t0
        done = epoch + 1
        if rank == 0:
            row = {"epoch": done, "step": step, "lr": optimizer.param_groups[0]["lr"],
                   "train": {k: v / n_samples for k, v in sums.items()},
                   "samples_per_s": n_samples / elapsed, "epoch_s": elapsed}
            if done % cfg.val_every == 0 or done == cfg.epochs:
                row.update(_validation_row(model, val_ds, train_eval_ds, cfg.batch_size, device))
                val = {"l1_chamfer": row["val_l1_chamfer"], "f": row["val_f"]}
                better, score = _better(cfg, row, best_score)
                if better:
                    best_score, best_val, best_epoch = score, val, done
                    checkpoint(best_path, done)
            checkpoint(last_path, done)
            metrics.append(row)
            with metrics_path.open("a") as f:
                f.write(json.dumps(row) + "\n")
            if "val_l1_chamfer" in row:
                _plot_curves(metrics, run_dir / "loss_curve.png")
        if world > 1:
            torch.distributed.barrier()
    bar.close()
    if own_group:
        torch.distributed.destroy_process_group()
    return {"run_dir": str(run_dir), "epoch": max(cfg.epochs, start_epoch),
            "best_val_l1_chamfer": best_val["l1_chamfer"], "best_val_f": best_val["f"], "best_epoch": best_epoch,
            "final_val_l1_chamfer": None if val is None else val["l1_chamfer"],
            "final_val_f": None if val is None else val["f"], "select_by": cfg.select_by,
            "validated_on": validated_on,
            "last": str(last_path), "best": str(best_path)}
