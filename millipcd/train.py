"""Training of the MilliPCD network (paper Section 5.2): Adam, step-decayed learning rate, validation
L1-Chamfer, checkpoints that resume exactly, fine-tuning from a checkpoint, DDP under ``torchrun``.

``train(data_dir, run_dir, preset="small", epochs=..., ...)`` is the API; ``millipcd train`` wraps it.
It is :func:`train_loop`, the project's one training loop (run folder, resume, checkpoints, metrics,
validation, best/last, DDP), with :class:`MilliPCDStep`: a :class:`ModelStep` is all a model adds to it
(build, one optimisation step, predictions for validation, checkpoint writing); DeepPoint's is
:class:`millipcd.baselines.deeppoint.DeepPointStep`.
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
import itertools
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

from millipcd.data import PatchDataset, manifest_hash
from millipcd.losses import LossWeights, l1_chamfer, total_loss
from millipcd.metrics import precision_recall_f
from millipcd.model import MilliPCD, preset as model_preset, read_checkpoint, save_checkpoint
from millipcd.model_config import PRESETS, GlobalConfig, ModelConfig
from millipcd.train_config import DEFAULT_EPOCHS, FREEZABLE, TrainConfig, check_select_by  # noqa: F401 (API)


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
def evaluate_patches(model, ds: PatchDataset, batch_size: int, device, limit: int | None,
                     predict) -> dict:
    """Means over the first ``limit`` (default all) patches of ``ds``, eval mode: ``l1_chamfer`` [m] of the
    fixed-size dense output, and ``precision``, ``recall``, ``f`` at F_THRESHOLD of the clouds that
    ``predict(x, intensity) -> (dense [B, M, 3], clouds)`` returns (a ModelStep's ``predict``)."""
    was = model.training
    model.eval()
    n = len(ds) if limit is None else min(limit, len(ds))
    sums, count = {"l1_chamfer": 0.0, "precision": 0.0, "recall": 0.0, "f": 0.0}, 0
    for batch in _loader(ds, [list(range(i, min(i + batch_size, n))) for i in range(0, n, batch_size)], 0):
        x, gt, inten = batch["input"].to(device), batch["gt"].to(device), batch["intensity"].to(device)
        dense, clouds = predict(x, inten)
        sums["l1_chamfer"] += l1_chamfer(dense, gt).sum().item()
        for pred, g in zip(clouds, gt):
            prf = precision_recall_f(pred.cpu().numpy(), g.cpu().numpy(), F_THRESHOLD)
            for key, v in zip(("precision", "recall", "f"), prf):
                sums[key] += v
        count += len(x)
    model.train(was)
    return {k: v / max(count, 1) for k, v in sums.items()}


def _validation_row(model, val_ds, train_eval_ds, batch_size, device, predict) -> dict:
    """The validation entries of a metrics row: ``val_l1_chamfer``, ``val_precision/recall/f`` and the same
    ``train_...`` on up to 32 unaugmented training patches (the fit, for the learning curves)."""
    row = {f"val_{k}": v for k, v in evaluate_patches(model, val_ds, batch_size, device, None, predict).items()}
    row.update({f"train_{k}": v for k, v in
                evaluate_patches(model, train_eval_ds, batch_size, device, 32, predict).items()})
    return row


def _preset_options(cfg: TrainConfig, train_ds: PatchDataset) -> dict:
    """The fields over ``cfg.preset`` of a new run's model: ``model_options``, the dataset's point counts and,
    for the decoder that can drop it, ``use_score``."""
    options = {**cfg.model_options, "input_points": train_ds.input_points, "output_points": train_ds.output_points}
    base = PRESETS.get(cfg.preset)   # an unknown name: model_preset's error
    if isinstance(base, GlobalConfig):
        options["use_score"] = cfg.use_score
    elif base is not None and not cfg.use_score:
        raise ValueError(f"model config: the {base.decoder} decoder (preset {cfg.preset}) needs the score "
                         "predictor (use_score)")
    return options


def _apply_freeze(model: MilliPCD, freeze) -> None:
    for name in freeze:
        if name not in FREEZABLE:
            raise ValueError(f"cannot freeze {name!r} (choose from {list(FREEZABLE)})")
        part = getattr(model, name, None)
        if part is None:
            what = {"score": "score predictor", "extractor": "feature extractor", "seed": "seed generator"}[name]
            raise ValueError(f"cannot freeze {name!r}: this model has no {what}")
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


def average_gradients(params) -> None:
    """All-reduce mean of the gradients of ``params`` over the process group (data parallel by hand, for a
    step that DistributedDataParallel cannot wrap, such as a GAN's two optimisers)."""
    world = torch.distributed.get_world_size()
    for p in params:
        if p.grad is not None:
            torch.distributed.all_reduce(p.grad)
            p.grad /= world


class ModelStep:
    """What :func:`train_loop` needs of a model: build it, take one optimisation step, predict for
    validation, and write / read its checkpoints. The loop owns everything else (run folder, resume,
    metrics.jsonl, validation, best.pt/last.pt, loss_curve.png, DDP, the seeds of every random draw).

    A step's training config is a dataclass with at least ``epochs``, ``batch_size``, ``val_every``,
    ``seed``, ``augment``, ``max_translation`` (and optionally ``num_workers``, ``select_by``); it is
    stored in every checkpoint as ``train_config`` (plain JSON) and reused on resume.

    Subclasses set ``name`` (the progress bar's label) and ``model`` (the :class:`torch.nn.Module` that
    is validated and saved) in :meth:`build`, and implement the methods that raise here.
    """

    name = "train"
    model: torch.nn.Module

    def read_checkpoint(self, path) -> dict:
        """The checkpoint dict at ``path`` (one-line errors naming the file)."""
        raise NotImplementedError

    def new_config(self, epochs: int | None, batch_size: int | None, options: dict):
        """The training config of a new run (``options``: other fields of the config)."""
        raise NotImplementedError

    def config_from_checkpoint(self, train_config: dict):
        """The training config stored in a checkpoint (its ``train_config``)."""
        raise NotImplementedError

    def check_config(self, cfg, resume: bool) -> None:
        """Settings that contradict each other: a one-line ValueError (before any data is read)."""

    def build(self, cfg, train_ds: PatchDataset, data_dir: Path, state: dict | None, device) -> None:
        """Build the model(s) and optimiser(s) on ``device`` (seeded by the loop); ``state``: the checkpoint
        of a resumed run, whose weights and optimiser states are restored."""
        raise NotImplementedError

    def distribute(self, device, world: int) -> None:
        """Under DDP (``world`` > 1 processes): wrap what :meth:`train_step` runs."""

    def train_mode(self) -> None:
        self.model.train()

    def train_step(self, batch: dict, gen: torch.Generator) -> dict:
        """One optimisation step on ``batch`` (the dataset's dict, on the model's device) -> the batch's
        mean loss values by name (tensors or floats; ``total`` is the one shown in the progress bar).
        ``gen``: the step's random source (seeded by seed, step and rank)."""
        raise NotImplementedError

    def end_epoch(self) -> None:
        """After each epoch (a learning-rate schedule steps here)."""

    def lr(self) -> float:
        """The learning rate that the epoch's metrics row reports (``lr``)."""
        raise NotImplementedError

    def predict(self, x: torch.Tensor, intensity: torch.Tensor):
        """Eval-mode outputs for validation: ``(dense [B, M, 3], clouds)``: L1-Chamfer is taken of
        ``dense``, precision / recall / F of each cloud of ``clouds``."""
        raise NotImplementedError

    def save(self, path: Path, **entries) -> None:
        """Write a checkpoint holding the model, its optimisers and the loop's ``entries`` (epoch,
        global_step, train_config, data_dir, dataset_hash, best_val_l1_chamfer, best_val_f, best_epoch)."""
        raise NotImplementedError


class MilliPCDStep(ModelStep):
    """The MilliPCD network (paper Section 5.2): Adam with a step-decayed learning rate, the loss
    alpha * L_score + L_EMD + L_ChD + beta * L_seed, fine-tuning from ``init`` with ``freeze``."""

    name = "train"

    def __init__(self, preset: str = "small", init=None, freeze=()):
        self.preset, self.init, self.freeze = preset, init, tuple(freeze)

    def read_checkpoint(self, path) -> dict:
        return read_checkpoint(path)

    def new_config(self, epochs, batch_size, options) -> TrainConfig:
        cfg = TrainConfig(preset=self.preset, epochs=epochs,   # None: the preset's (TrainConfig)
                          freeze=self.freeze, init=None if self.init is None else str(self.init), **options)
        if batch_size is not None:
            cfg.batch_size = batch_size
        return cfg

    def config_from_checkpoint(self, train_config: dict) -> TrainConfig:
        return TrainConfig(**{**train_config, "freeze": tuple(train_config["freeze"])})

    def check_config(self, cfg, resume: bool) -> None:
        if cfg.freeze and not (cfg.init or resume):
            raise ValueError("freeze needs init (a pretrained checkpoint to keep fixed)")

    def build(self, cfg, train_ds, data_dir, state, device) -> None:
        self.cfg = cfg
        if state is not None:
            model_cfg = ModelConfig.from_dict(state["model_config"])
        elif cfg.init:
            init_state = read_checkpoint(cfg.init)
            model_cfg = ModelConfig.from_dict(init_state["model_config"])
        else:
            try:
                model_cfg = model_preset(cfg.preset, **_preset_options(cfg, train_ds))
            except ValueError as e:
                raise ValueError(f"{data_dir / 'dataset.json'}: {e}") from None
        if (model_cfg.input_points, model_cfg.output_points) != (train_ds.input_points, train_ds.output_points):
            raise ValueError(f"{data_dir / 'dataset.json'}: {train_ds.input_points} -> {train_ds.output_points} "
                             f"points, the model takes {model_cfg.input_points} -> {model_cfg.output_points}")
        self.model_cfg = model_cfg
        self.model = self.net = MilliPCD(model_cfg).to(device)
        if state is None and cfg.init:
            self.model.load_state_dict(init_state["model"])
        _apply_freeze(self.model, cfg.freeze)
        params = [p for p in self.model.parameters() if p.requires_grad]
        self.optimizer = torch.optim.Adam(params, lr=cfg.lr)
        self.scheduler = torch.optim.lr_scheduler.StepLR(self.optimizer, step_size=cfg.lr_step_epochs,
                                                         gamma=cfg.lr_gamma)
        if state is not None:
            self.model.load_state_dict(state["model"])
            self.optimizer.load_state_dict(state["optimizer"])
            self.scheduler.load_state_dict(state["scheduler"])
        self.weights = LossWeights(cfg.alpha, cfg.beta, cfg.emd_points, cfg.score_target)

    def distribute(self, device, world: int) -> None:
        self.net = torch.nn.parallel.DistributedDataParallel(
            self.model, device_ids=[device.index] if device.type == "cuda" else None)

    def train_mode(self) -> None:
        _set_train_mode(self.model, self.cfg.freeze)

    def train_step(self, batch, gen) -> dict:
        x, gt = batch["input"], batch["gt"]
        parts = total_loss(self.net(x, batch["intensity"]), x, gt, self.weights, gen, self.model_cfg)
        self.optimizer.zero_grad(set_to_none=True)
        parts["total"].backward()
        self.optimizer.step()
        return parts

    def end_epoch(self) -> None:
        self.scheduler.step()

    def lr(self) -> float:
        return self.optimizer.param_groups[0]["lr"]

    def predict(self, x, intensity):
        # one forward pass: the fixed-size dense output and what `reconstruct` keeps (validation patches
        # already have input_points points, so reconstruct's resampling never applies here)
        out = self.model(x, intensity)
        return out["dense"], self.model.kept_points(x, intensity=intensity, out=out)

    def save(self, path, **entries) -> None:
        save_checkpoint(path, self.model, optimizer=self.optimizer.state_dict(),
                        scheduler=self.scheduler.state_dict(), **entries)


def _value(v) -> float:
    return v.item() if isinstance(v, torch.Tensor) else float(v)


_GROUPS_OPENED = itertools.count(1)


def _open_group(backend: str) -> None:
    """Open the default process group (``env://``, as torchrun sets it) under a store prefix of its own.

    torch names a default group made again after ``destroy_process_group`` as it named the one destroyed, so
    its rendezvous can read the addresses that group left in torchrun's store and connect to a peer's closed
    port ("Gloo connectFullMesh failed ... Connection refused", or a hang; CHANGELOG.md has the figures). Every
    rank opens groups in the same order, so the count agrees across ranks.
    """
    from torch.distributed.rendezvous import rendezvous

    store, rank, size = next(rendezvous("env://"))
    store = torch.distributed.PrefixStore(f"millipcd-train-{next(_GROUPS_OPENED)}", store)
    torch.distributed.init_process_group(backend, store=store, rank=rank, world_size=size)


def train_loop(step: ModelStep, data_dir, run_dir, epochs: int | None = None, batch_size: int | None = None,
               device: str = "cpu", resume: bool = False, progress: bool = True, options: dict | None = None) -> dict:
    """Train (or resume) the model of ``step`` in ``run_dir``; the one training loop of the project (MilliPCD:
    :func:`train`; DeepPoint: :func:`millipcd.baselines.deeppoint.train_deeppoint`). Returns the summary
    dict of :func:`train`.

    ``data_dir``: a patch dataset (may be None on resume: the stored one). ``epochs``: total epochs (on
    resume a larger value extends the run). ``options``: other fields of the step's training config (new
    runs only). Under ``torchrun`` (WORLD_SIZE > 1): DistributedDataParallel (gloo on CPU, NCCL on CUDA),
    each process takes ``batch_size`` samples per step, only rank 0 writes the run directory, and every rank
    refuses a run folder that already holds a run (so none is left waiting for the others).
    """
    if str(device).startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device {device!r}: CUDA is not available on this machine")
    world = _dist_info()[0]
    # A group this call opens is closed on every way out, errors included: a process that exits with a live
    # gloo group can abort in its C++ teardown ("terminate called without an active exception").
    own_group = world > 1 and not torch.distributed.is_initialized()
    if own_group:
        _open_group("nccl" if str(device).startswith("cuda") else "gloo")
    try:
        return _train_loop(step, data_dir, run_dir, epochs, batch_size, device, resume, progress, options)
    finally:
        if own_group:
            torch.distributed.destroy_process_group()


def _train_loop(step: ModelStep, data_dir, run_dir, epochs, batch_size, device, resume, progress, options) -> dict:
    """:func:`train_loop` inside its process group (if any)."""
    world, rank, local_rank = _dist_info()
    if world > 1 and str(device).startswith("cuda"):
        device = f"cuda:{local_rank}"
    device = torch.device(device)
    run_dir = Path(run_dir)
    last_path, best_path, metrics_path = run_dir / "last.pt", run_dir / "best.pt", run_dir / "metrics.jsonl"

    if resume:
        state = step.read_checkpoint(last_path)
        cfg = step.config_from_checkpoint(state["train_config"])
        if epochs is not None:
            cfg.epochs = epochs
        data_dir = Path(data_dir or state["data_dir"])
        if manifest_hash(data_dir) != state["dataset_hash"]:
            raise ValueError(f"{data_dir / 'dataset.json'}: differs from the dataset {last_path} was trained on")
    else:
        if last_path.exists() or best_path.exists():  # every rank: one raising alone leaves the others hanging
            raise FileExistsError(f"{run_dir}: already holds a run (use resume to continue it)")
        cfg = step.new_config(epochs, batch_size, dict(options or {}))
        data_dir = Path(data_dir)
        state = None
    step.check_config(cfg, resume)
    select_by = cfg.select_by   # checked by the config itself (TrainConfig, DeepPointConfig)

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
    step.build(cfg, train_ds, data_dir, state, device)
    model = step.model
    start_epoch, global_step, best_score, best_epoch = 0, 0, -float("inf"), -1
    best_val = {"l1_chamfer": float("inf"), "f": 0.0}
    if state is not None:
        start_epoch, global_step = state["epoch"], state["global_step"]
        best_epoch = state["best_epoch"]
        best_val = {"l1_chamfer": state["best_val_l1_chamfer"], "f": state.get("best_val_f", 0.0)}
        best_score = best_val["f"] if select_by == "f" else -best_val["l1_chamfer"]
    if world > 1:
        step.distribute(device, world)
    dataset_hash = manifest_hash(data_dir)

    def validation_row() -> dict:
        return _validation_row(model, val_ds, train_eval_ds, cfg.batch_size, device, step.predict)

    def checkpoint(path: Path, epoch: int) -> None:
        step.save(path, epoch=epoch, global_step=global_step, train_config=dataclasses.asdict(cfg),
                  data_dir=str(data_dir), dataset_hash=dataset_hash, best_val_l1_chamfer=best_val["l1_chamfer"],
                  best_val_f=best_val["f"], best_epoch=best_epoch)

    metrics = []
    if rank == 0:
        run_dir.mkdir(parents=True, exist_ok=True)
        metrics = _read_metrics(metrics_path, start_epoch)
        metrics_path.write_text("".join(json.dumps(m) + "\n" for m in metrics))
        if state is None:  # epoch 0: the starting point of the curves
            metrics.append({"epoch": 0, "step": 0, **validation_row()})
            with metrics_path.open("a") as f:
                f.write(json.dumps(metrics[-1]) + "\n")

    from tqdm import tqdm

    num_workers = cfg.num_workers
    steps_per_epoch = len(_epoch_batches(len(train_ds), cfg.batch_size, cfg.seed, 0, world, rank))
    bar = tqdm(total=max(cfg.epochs - start_epoch, 0) * steps_per_epoch, disable=not progress or rank != 0,
               desc=f"{step.name} {run_dir.name}", unit="step", file=sys.stderr)
    val = None
    for epoch in range(start_epoch, cfg.epochs):
        step.train_mode()
        train_ds.set_epoch(epoch)
        sums, n_samples, t0 = {}, 0, time.perf_counter()
        for batch in _loader(train_ds, _epoch_batches(len(train_ds), cfg.batch_size, cfg.seed, epoch, world, rank),
                             num_workers):
            batch = {k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}
            n = len(batch["input"])
            gen = torch.Generator().manual_seed(_derived_seed(cfg.seed, global_step, rank))
            parts = step.train_step(batch, gen)
            global_step += 1
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + _value(v) * n
            n_samples += n
            bar.update(1)
            bar.set_postfix(epoch=epoch + 1, loss=f"{_value(parts['total']):.4f}",
                            samples_s=f"{n_samples / (time.perf_counter() - t0):.1f}")
        step.end_epoch()
        if world > 1:  # epoch means over all processes
            t = torch.tensor([sums[k] for k in sorted(sums)] + [n_samples], dtype=torch.float64)
            torch.distributed.all_reduce(t)
            sums, n_samples = dict(zip(sorted(sums), t[:-1].tolist())), int(t[-1])
        elapsed = time.perf_counter() - t0
        done = epoch + 1
        if rank == 0:
            row = {"epoch": done, "step": global_step, "lr": step.lr(),
                   "train": {k: v / n_samples for k, v in sums.items()},
                   "samples_per_s": n_samples / elapsed, "epoch_s": elapsed}
            if done % cfg.val_every == 0 or done == cfg.epochs:
                row.update(validation_row())
                val = {"l1_chamfer": row["val_l1_chamfer"], "f": row["val_f"]}
                score = row["val_f"] if select_by == "f" else -row["val_l1_chamfer"]
                if score > best_score:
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
    return {"run_dir": str(run_dir), "epoch": max(cfg.epochs, start_epoch),
            "best_val_l1_chamfer": best_val["l1_chamfer"], "best_val_f": best_val["f"], "best_epoch": best_epoch,
            "final_val_l1_chamfer": None if val is None else val["l1_chamfer"],
            "final_val_f": None if val is None else val["f"], "select_by": select_by,
            "validated_on": validated_on,
            "last": str(last_path), "best": str(best_path)}


def train(data_dir, run_dir, preset: str = "small", epochs: int | None = None, batch_size: int | None = None,
          device: str = "cpu", resume: bool = False, init=None, freeze=(), progress: bool = True,
          **options) -> dict:
    """Train (or resume) a MilliPCD run; returns a summary dict (``run_dir``, ``epoch``, ``best_epoch`` and
    that epoch's ``best_val_l1_chamfer`` and ``best_val_f``, ``final_val_l1_chamfer``, ``final_val_f``,
    ``select_by``, ``validated_on``, ``last``, ``best``).

    ``data_dir``: a patch dataset (docs/CONTRACTS.md); may be None on resume (the stored one is used).
    ``epochs``: total epochs of the run (default 30 for ``surface``, 700 for ``paper``, 100 for ``small``);
    on resume a larger value extends the run. ``init``: checkpoint to start from (fine-tuning; its model
    config is used); ``freeze``: blocks of ``init`` kept fixed (``score``, ``extractor``, ``seed``).
    ``options``: other :class:`TrainConfig` fields (``lr``, ``alpha``, ``beta``, ``emd_points``,
    ``val_every``, ``seed``, ...). The loop is :func:`train_loop` with a :class:`MilliPCDStep`.
    Under ``torchrun`` (WORLD_SIZE > 1) trains with DistributedDataParallel (gloo on CPU, NCCL on CUDA);
    only rank 0 writes the run directory. ``millipcd train`` also keeps freed memory in its process
    (:func:`millipcd.heap.retain_freed_memory`: 7-10 % of a paper-preset step on CPU); this function leaves
    the process's malloc alone.
    """
    return train_loop(MilliPCDStep(preset, init, freeze), data_dir, run_dir, epochs=epochs, batch_size=batch_size,
                      device=device, resume=resume, progress=progress, options=options)
