"""DeepPoint (Sun et al., "DeepPoint: a deep learning model for 3D reconstruction in point clouds via
mmWave radar", 2021), the learned baseline of the paper's Table 6, in plain torch.

Generator: a stack of DeepPoint blocks. Each block is a PointNet-style encoder (a shared per-point MLP,
max-pooled to a global code) and an MLP decoder that maps every point's (coordinates, own feature, global
code) to a bounded offset added to the point (the blocks' skip connections); so the generator outputs as
many points as it takes (``[B, N, 3] -> [B, N, 3]``). Discriminator: a conditional PointNet (shared MLPs,
max pools, MLP head) that scores a cloud, given the input it came from, real (ground truth) or fake
(generator output). Objective: generator = squared Chamfer to the ground truth + ``adv_weight`` x the
non-saturating GAN loss; discriminator = binary cross-entropy on real and fake clouds.

Both networks work in the normalised frame of the *input* cloud (:func:`millipcd.model.normalise`:
centred, unit RMS radius), so rooms of different sizes train alike and the discriminator sees real and
fake clouds in the same frame; the generator's output is mapped back to metres.

``train_deeppoint(data_dir, run_dir, epochs, batch_size, seed, device)`` follows the conventions of
:mod:`millipcd.train`: ``RUN/last.pt``, ``best.pt`` (lowest validation L1-Chamfer), ``metrics.jsonl`` (one
JSON object per epoch, epoch 0 = the untrained model) and exact resume: the model init (seed), the epoch's
sample order (seed, epoch) and augmentation (seed, epoch, index) are functions of the seed and position.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from millipcd.data import PatchDataset, manifest_hash
from millipcd.losses import chamfer, l1_chamfer
from millipcd.model import normalise
from millipcd.model.network import as_point_batch
from millipcd.model.checkpoint import build_model, read_checkpoint, save_atomic
from millipcd.model.ops import shared_mlp

CHECKPOINT_FORMAT = "deeppoint-checkpoint"
CHECKPOINT_VERSION = 1


@dataclass
class DeepPointConfig:
    """Everything needed to rebuild a :class:`DeepPoint` (stored in every checkpoint)."""

    input_points: int = 1024             # informative: the generator takes any number of points
    output_points: int = 2048            # size of the ground truth it was trained against
    blocks: int = 2
    encoder: tuple = (64, 128, 256)      # per-point MLP widths; the last is the global code size
    decoder: tuple = (128, 64)
    offset_scale: float = 0.5            # |offset| bound per block, normalised units
    disc_encoder: tuple = (64, 128, 256)
    disc_head: tuple = (128,)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "DeepPointConfig":
        names = {f.name for f in dataclasses.fields(cls)}
        if set(d) - names:
            raise ValueError(f"DeepPoint config: unknown fields {sorted(set(d) - names)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


class DeepPointBlock(nn.Module):
    """PointNet encoder + per-point MLP decoder: ``x [B, N, 3] -> x + offset [B, N, 3]`` (normalised)."""

    def __init__(self, encoder, decoder, offset_scale: float):
        super().__init__()
        self.encoder = shared_mlp((3, *encoder))
        self.decoder = shared_mlp((3 + 2 * encoder[-1], *decoder, 3), last_act=False)
        self.offset_scale = offset_scale

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f = self.encoder(x)                                    # [B, N, C]
        g = f.amax(dim=1, keepdim=True).expand_as(f)           # global code, [B, N, C]
        return x + self.offset_scale * torch.tanh(self.decoder(torch.cat([x, f, g], -1)))


class Discriminator(nn.Module):
    """Conditional PointNet critic (the GAN is conditioned on the radar input, as in DeepPoint/3DRIMR):
    candidate cloud ``[B, M, 3]`` (any M) and the input it should explain ``[B, N, 3]``, both normalised
    -> logit ``[B]`` (real > 0)."""

    def __init__(self, encoder, head):
        super().__init__()
        self.encoder = shared_mlp((3, *encoder))
        self.condition = shared_mlp((3, *encoder))
        self.head = shared_mlp((2 * encoder[-1], *head, 1), last_act=False)

    def forward(self, x: torch.Tensor, condition: torch.Tensor) -> torch.Tensor:
        code = torch.cat([self.encoder(x).amax(dim=1), self.condition(condition).amax(dim=1)], -1)
        return self.head(code)[:, 0]


class DeepPoint(nn.Module):
    """Generator (``blocks`` DeepPoint blocks) and discriminator.

    ``forward(points float [B, N, 3] m) -> dense float [B, N, 3] m`` (the generator); the discriminator is
    ``self.discriminator``, used in training only.
    """

    def __init__(self, config: DeepPointConfig):
        super().__init__()
        self.config = c = config
        self.generator = nn.ModuleList(DeepPointBlock(c.encoder, c.decoder, c.offset_scale) for _ in range(c.blocks))
        self.discriminator = Discriminator(c.disc_encoder, c.disc_head)

    def generate_normalised(self, xn: torch.Tensor) -> torch.Tensor:
        for block in self.generator:
            xn = block(xn)
        return xn

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be [B, N, 3], got {list(points.shape)}")
        xn, centre, scale = normalise(points)
        return self.generate_normalised(xn) * scale + centre

    @torch.no_grad()
    def reconstruct(self, points):
        """Inference: ``points [B, N, 3]`` or ``[N, 3]`` (m, torch or numpy) -> the same shape and type
        (numpy comes back float32). Runs in eval mode on the model's device."""
        pts, single, is_numpy = as_point_batch(points)
        device = next(self.parameters()).device
        was = self.training
        self.eval()
        try:
            out = self(pts.to(device=device, dtype=torch.float32))
        finally:
            self.train(was)
        out = out[0] if single else out
        return out.cpu().numpy() if is_numpy else out.to(points.device)


# --- checkpoints -----------------------------------------------------------------------------------------

def read_deeppoint_checkpoint(path, device="cpu") -> dict:
    """The raw checkpoint dict; ``FileNotFoundError``/``ValueError`` naming the file when unusable."""
    return read_checkpoint(path, device, fmt=CHECKPOINT_FORMAT, version=CHECKPOINT_VERSION, kind="DeepPoint")


def load_deeppoint(path, device="cpu") -> tuple[DeepPoint, DeepPointConfig]:
    """``(model in eval mode on device, its config)`` from a checkpoint written by :func:`train_deeppoint`."""
    return build_model(path, read_deeppoint_checkpoint(path, device), DeepPointConfig, DeepPoint, device)


# --- training --------------------------------------------------------------------------------------------

@dataclass
class DeepPointTrainConfig:
    """Training settings (stored in checkpoints; a resumed run reuses them)."""

    epochs: int = 100
    batch_size: int = 16
    lr: float = 1e-3                     # generator (Adam, betas 0.5/0.999 as usual for GANs)
    lr_d: float = 1e-4                   # discriminator: slower, so it does not win outright
    adv_weight: float = 0.01             # GAN loss weight beside the (normalised) Chamfer loss
    val_every: int = 5
    seed: int = 0
    augment: bool = True
    max_translation: float = 0.2         # [m]
    model: dict = dataclasses.field(default_factory=dict)   # DeepPointConfig overrides


def _derived_seed(*parts: int) -> int:
    """A 63-bit seed from integers (same mixing as millipcd.train)."""
    return int(np.random.SeedSequence(list(parts)).generate_state(2, np.uint64)[0] >> np.uint64(1))


def _epoch_batches(n: int, batch_size: int, seed: int, epoch: int) -> list[list[int]]:
    perm = torch.randperm(n, generator=torch.Generator().manual_seed(_derived_seed(seed, epoch))).tolist()
    return [perm[i:i + batch_size] for i in range(0, n, batch_size)]


@torch.no_grad()
def evaluate_l1_chamfer(model: DeepPoint, ds: PatchDataset, batch_size: int, device) -> float:
    """Mean L1-Chamfer [m] of the generator's output over all patches of ``ds`` (eval mode)."""
    was = model.training
    model.eval()
    total = 0.0
    for i in range(0, len(ds), batch_size):
        items = [ds[j] for j in range(i, min(i + batch_size, len(ds)))]
        x = torch.stack([it["input"] for it in items]).to(device)
        gt = torch.stack([it["gt"] for it in items]).to(device)
        total += l1_chamfer(model(x), gt).sum().item()
    model.train(was)
    return total / max(len(ds), 1)


def _step(model: DeepPoint, opt_g, opt_d, x: torch.Tensor, gt: torch.Tensor, cfg: DeepPointTrainConfig) -> dict:
    """One GAN step (discriminator, then generator) on a batch; returns the batch's loss values."""
    bce = nn.functional.binary_cross_entropy_with_logits
    xn, centre, scale = normalise(x)
    gtn = (gt - centre) / scale
    fake = model.generate_normalised(xn)
    d_real, d_fake = model.discriminator(gtn, xn), model.discriminator(fake.detach(), xn)
    loss_d = 0.5 * (bce(d_real, torch.ones_like(d_real)) + bce(d_fake, torch.zeros_like(d_fake)))
    opt_d.zero_grad(set_to_none=True)
    loss_d.backward()
    opt_d.step()
    d_gen = model.discriminator(fake, xn)
    adv = bce(d_gen, torch.ones_like(d_gen))
    cd = chamfer(fake, gtn).mean()
    loss_g = cd + cfg.adv_weight * adv
    opt_g.zero_grad(set_to_none=True)
    loss_g.backward()            # also fills the discriminator's grads; opt_d zeroes them next step
    opt_g.step()
    with torch.no_grad():
        l1 = l1_chamfer(fake * scale + centre, gt).mean()
    return {"total": loss_g.item(), "chamfer_normalised": cd.item(), "adversarial": adv.item(),
            "discriminator": loss_d.item(), "l1_chamfer": l1.item()}


def train_deeppoint(data_dir, run_dir, epochs: int | None = None, batch_size: int | None = None, seed: int = 0,
                    device: str = "cpu", resume: bool = False, progress: bool = True, **options) -> dict:
    """Train (or resume) a DeepPoint run; returns ``run_dir``, ``epoch``, ``best_val_l1_chamfer``,
    ``best_epoch``, ``final_val_l1_chamfer``, ``last``, ``best`` (as :func:`millipcd.train.train`).

    ``data_dir``: a patch dataset; may be None on resume. ``epochs``: total epochs (default 100; on resume a
    larger value extends the run). ``options``: other :class:`DeepPointTrainConfig` fields (``lr``,
    ``lr_d``, ``adv_weight``, ``val_every``, ``augment``, ``model`` = DeepPointConfig overrides).
    """
    device = torch.device(device)
    run_dir = Path(run_dir)
    last_path, best_path, metrics_path = run_dir / "last.pt", run_dir / "best.pt", run_dir / "metrics.jsonl"
    if resume:
        state = read_deeppoint_checkpoint(last_path)
        cfg = DeepPointTrainConfig(**state["train_config"])
        if epochs is not None:
            cfg.epochs = epochs
        data_dir = Path(data_dir or state["data_dir"])
        if manifest_hash(data_dir) != state["dataset_hash"]:
            raise ValueError(f"{data_dir / 'dataset.json'}: differs from the dataset {last_path} was trained on")
    else:
        if last_path.exists() or best_path.exists():
            raise FileExistsError(f"{run_dir}: already holds a run (use resume to continue it)")
        cfg = DeepPointTrainConfig(seed=seed, **options)
        cfg.epochs = epochs if epochs is not None else cfg.epochs
        cfg.batch_size = batch_size if batch_size is not None else cfg.batch_size
        data_dir, state = Path(data_dir), None

    train_ds = PatchDataset(data_dir, "train", cfg.augment, cfg.seed, cfg.max_translation)
    val_ds = PatchDataset(data_dir, "val")
    if len(val_ds) == 0:   # no validation split: report the fit of the (unaugmented) training patches
        val_ds = PatchDataset(data_dir, "train")
    if len(train_ds) == 0:
        raise ValueError(f"{data_dir / 'dataset.json'}: no training patches")
    torch.manual_seed(cfg.seed)
    model_cfg = (DeepPointConfig.from_dict(state["model_config"]) if state is not None else
                 DeepPointConfig(**{"input_points": train_ds.input_points,
                                    "output_points": train_ds.output_points, **cfg.model}))
    model = DeepPoint(model_cfg).to(device)
    opt_g = torch.optim.Adam(model.generator.parameters(), lr=cfg.lr, betas=(0.5, 0.999))
    opt_d = torch.optim.Adam(model.discriminator.parameters(), lr=cfg.lr_d, betas=(0.5, 0.999))
    start_epoch, step, best_val, best_epoch = 0, 0, float("inf"), -1
    if state is not None:
        model.load_state_dict(state["model"])
        opt_g.load_state_dict(state["opt_g"])
        opt_d.load_state_dict(state["opt_d"])
        start_epoch, step = state["epoch"], state["global_step"]
        best_val, best_epoch = state["best_val_l1_chamfer"], state["best_epoch"]
    dataset_hash = manifest_hash(data_dir)

    def checkpoint(path: Path, epoch: int) -> None:
        save_atomic(path, {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
                     "model_config": model_cfg.to_dict(), "model": model.state_dict(),
                     "opt_g": opt_g.state_dict(), "opt_d": opt_d.state_dict(), "epoch": epoch,
                     "global_step": step, "train_config": dataclasses.asdict(cfg), "data_dir": str(data_dir),
                     "dataset_hash": dataset_hash, "best_val_l1_chamfer": best_val, "best_epoch": best_epoch})

    run_dir.mkdir(parents=True, exist_ok=True)
    rows = [json.loads(l) for l in metrics_path.read_text().splitlines() if l.strip()] if metrics_path.exists() else []
    rows = [r for r in rows if r["epoch"] <= start_epoch]   # drop epochs after the checkpoint (a crash)
    if state is None:
        rows = [{"epoch": 0, "step": 0, "val_l1_chamfer": evaluate_l1_chamfer(model, val_ds, cfg.batch_size, device)}]
    metrics_path.write_text("".join(json.dumps(r) + "\n" for r in rows))

    from tqdm import tqdm

    steps_per_epoch = len(_epoch_batches(len(train_ds), cfg.batch_size, cfg.seed, 0))
    bar = tqdm(total=max(cfg.epochs - start_epoch, 0) * steps_per_epoch, disable=not progress,
               desc=f"deeppoint {run_dir.name}", unit="step", file=sys.stderr)
    val = None
    for epoch in range(start_epoch, cfg.epochs):
        model.train()
        train_ds.set_epoch(epoch)
        sums, n, t0 = {}, 0, time.perf_counter()
        for idx in _epoch_batches(len(train_ds), cfg.batch_size, cfg.seed, epoch):
            items = [train_ds[i] for i in idx]
            x = torch.stack([it["input"] for it in items]).to(device)
            gt = torch.stack([it["gt"] for it in items]).to(device)
            parts = _step(model, opt_g, opt_d, x, gt, cfg)
            step += 1
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + v * len(idx)
            n += len(idx)
            bar.update(1)
            bar.set_postfix(epoch=epoch + 1, loss=f"{parts['total']:.4f}")
        done = epoch + 1
        row = {"epoch": done, "step": step, "train": {k: v / n for k, v in sums.items()},
               "epoch_s": time.perf_counter() - t0}
        if done % cfg.val_every == 0 or done == cfg.epochs:
            val = row["val_l1_chamfer"] = evaluate_l1_chamfer(model, val_ds, cfg.batch_size, device)
            if val < best_val:
                best_val, best_epoch = val, done
                checkpoint(best_path, done)
        checkpoint(last_path, done)
        with metrics_path.open("a") as f:
            f.write(json.dumps(row) + "\n")
    bar.close()
    return {"run_dir": str(run_dir), "epoch": max(cfg.epochs, start_epoch), "best_val_l1_chamfer": best_val,
            "best_epoch": best_epoch, "final_val_l1_chamfer": val, "last": str(last_path), "best": str(best_path)}
