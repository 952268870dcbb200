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

``train_deeppoint(data_dir, run_dir, epochs, batch_size, seed, device)`` is :func:`millipcd.train.train_loop`
(the one training loop) with :class:`DeepPointStep`: ``RUN/last.pt``, ``best.pt`` (lowest validation
L1-Chamfer by default), ``metrics.jsonl`` (one JSON object per epoch, epoch 0 = the untrained model, the
fields of MilliPCD's), ``loss_curve.png``, exact resume and DDP under ``torchrun``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
from torch import nn

from millipcd.losses import chamfer, l1_chamfer
from millipcd.model import normalise
from millipcd.model.network import as_point_batch
from millipcd.model.checkpoint import build_model, read_checkpoint, save_atomic
from millipcd.model.ops import shared_mlp
from millipcd.baselines.deeppoint_config import DeepPointTrainConfig  # noqa: F401 (API)
from millipcd.train import ModelStep, average_gradients, train_loop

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


# --- training ---------------------------------------------------------------------------------------

class DeepPointStep(ModelStep):
    """DeepPoint in :func:`millipcd.train.train_loop`: one GAN step (discriminator, then generator), two
    Adam optimisers (``lr``, ``lr_d``), the generator's loss = normalised Chamfer + ``adv_weight`` x GAN.
    Under DDP the gradients of each optimiser's parameters are averaged over the processes before it steps
    (DistributedDataParallel cannot wrap the discriminator's three passes per step; the networks hold no
    buffers, so nothing else needs syncing)."""

    name = "deeppoint"

    def read_checkpoint(self, path) -> dict:
        return read_deeppoint_checkpoint(path)

    def new_config(self, epochs, batch_size, options) -> DeepPointTrainConfig:
        cfg = DeepPointTrainConfig(**options)
        cfg.epochs = epochs if epochs is not None else cfg.epochs
        cfg.batch_size = batch_size if batch_size is not None else cfg.batch_size
        return cfg

    def config_from_checkpoint(self, train_config: dict) -> DeepPointTrainConfig:
        return DeepPointTrainConfig.from_dict(train_config)

    def build(self, cfg, train_ds, data_dir, state, device) -> None:
        self.cfg, self.world = cfg, 1
        self.model_cfg = (DeepPointConfig.from_dict(state["model_config"]) if state is not None else
                          DeepPointConfig(**{"input_points": train_ds.input_points,
                                             "output_points": train_ds.output_points, **cfg.model_options}))
        self.model = DeepPoint(self.model_cfg).to(device)
        self.opt_g = torch.optim.Adam(self.model.generator.parameters(), lr=cfg.lr, betas=(0.5, 0.999))
        self.opt_d = torch.optim.Adam(self.model.discriminator.parameters(), lr=cfg.lr_d, betas=(0.5, 0.999))
        if state is not None:
            self.model.load_state_dict(state["model"])
            self.opt_g.load_state_dict(state["opt_g"])
            self.opt_d.load_state_dict(state["opt_d"])

    def distribute(self, device, world: int) -> None:
        self.world = world

    def _step(self, opt, loss) -> None:
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if self.world > 1:
            average_gradients(p for group in opt.param_groups for p in group["params"])
        opt.step()

    def train_step(self, batch, gen) -> dict:
        """One GAN step (discriminator, then generator) on a batch; returns the batch's loss values."""
        model, x, gt = self.model, batch["input"], batch["gt"]
        bce = nn.functional.binary_cross_entropy_with_logits
        xn, centre, scale = normalise(x)
        gtn = (gt - centre) / scale
        fake = model.generate_normalised(xn)
        d_real, d_fake = model.discriminator(gtn, xn), model.discriminator(fake.detach(), xn)
        loss_d = 0.5 * (bce(d_real, torch.ones_like(d_real)) + bce(d_fake, torch.zeros_like(d_fake)))
        self._step(self.opt_d, loss_d)
        d_gen = model.discriminator(fake, xn)
        adv = bce(d_gen, torch.ones_like(d_gen))
        cd = chamfer(fake, gtn).mean()
        loss_g = cd + self.cfg.adv_weight * adv
        self._step(self.opt_g, loss_g)   # also fills the discriminator's grads; opt_d zeroes them next step
        with torch.no_grad():
            l1 = l1_chamfer(fake * scale + centre, gt).mean()
        return {"total": loss_g.item(), "chamfer_normalised": cd.item(), "adversarial": adv.item(),
                "discriminator": loss_d.item(), "l1_chamfer": l1.item()}

    def lr(self) -> float:
        return self.opt_g.param_groups[0]["lr"]

    def predict(self, x, intensity):
        dense = self.model(x)
        return dense, dense

    def save(self, path, **entries) -> None:
        save_atomic(path, {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
                           "model_config": self.model_cfg.to_dict(), "model": self.model.state_dict(),
                           "opt_g": self.opt_g.state_dict(), "opt_d": self.opt_d.state_dict(), **entries})


def train_deeppoint(data_dir, run_dir, epochs: int | None = None, batch_size: int | None = None, seed: int = 0,
                    device: str = "cpu", resume: bool = False, progress: bool = True, **options) -> dict:
    """Train (or resume) a DeepPoint run with :func:`millipcd.train.train_loop` (run folder, metrics.jsonl,
    validation, best.pt/last.pt, loss_curve.png, exact resume and DDP as MilliPCD's); returns its summary
    (``run_dir``, ``epoch``, ``best_val_l1_chamfer``, ``best_val_f``, ``best_epoch``,
    ``final_val_l1_chamfer``, ``final_val_f``, ``last``, ``best``, ...).

    ``data_dir``: a patch dataset; may be None on resume. ``epochs``: total epochs (default 100; on resume a
    larger value extends the run). ``options``: other :class:`DeepPointTrainConfig` fields (``lr``,
    ``lr_d``, ``adv_weight``, ``val_every``, ``augment``, ``model_options`` = DeepPointConfig overrides).
    """
    return train_loop(DeepPointStep(), data_dir, run_dir, epochs=epochs, batch_size=batch_size, device=device,
                      resume=resume, progress=progress, options={"seed": seed, **options})
