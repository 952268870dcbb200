"""DeepPoint's training settings, torch-free (the command line builds ``millipcd train --model deeppoint``'s
options from them: :func:`millipcd.cli.types.add_config_options`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from millipcd.train_config import SELECT_BY, check_select_by, option


@dataclass
class DeepPointTrainConfig:
    """Training settings (stored in checkpoints; a resumed run reuses them)."""

    epochs: int = field(default=100, metadata=option("total epochs", lo=1))
    batch_size: int = field(default=16, metadata=option("samples per step and process", lo=1))
    lr: float = field(default=1e-3, metadata=option(       # Adam, betas 0.5/0.999 as usual for GANs
        "generator learning rate (Adam)", lo=0, lo_open=True))
    lr_d: float = field(default=1e-4, metadata=option(     # slower, so that it does not win outright
        "discriminator learning rate", lo=0, lo_open=True))
    adv_weight: float = field(default=0.01, metadata=option(
        "weight of the adversarial loss beside the (normalised) Chamfer loss", lo=0))
    val_every: int = field(default=5, metadata=option("validate every N epochs", lo=1))
    seed: int = field(default=0, metadata=option("seed of every random draw of the run", lo=0))
    augment: bool = field(default=True, metadata=option("no rotation/translation augmentation", flag="--no-augment"))
    max_translation: float = field(default=0.2, metadata=option("augmentation: largest shift per axis [m]", lo=0))
    model: dict = field(default_factory=dict, metadata=option("DeepPointConfig overrides", cli=False))
    num_workers: int = field(default=0, metadata=option("data loader processes", flag="--workers", lo=0))
    select_by: str = field(default="l1_chamfer", metadata=option(
        "best.pt by f (validation F@0.2 m, higher) or l1_chamfer (validation L1-Chamfer, lower)", choices=SELECT_BY))

    def __post_init__(self):
        check_select_by(self.select_by)
