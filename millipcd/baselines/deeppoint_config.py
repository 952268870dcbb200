"""DeepPoint's training settings, torch-free (the command line builds ``millipcd train --model deeppoint``'s
options from them: :func:`millipcd.cli.config_options.add_config_options`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from millipcd.options import option
from millipcd.train_config import SELECT_BY, RunConfig


@dataclass
class DeepPointTrainConfig(RunConfig):
    """Training settings (stored in checkpoints; a resumed run reuses them). ``model_options``: overrides of
    ``DeepPointConfig`` (checkpoints written before the field was shared call it ``model``)."""

    epochs: int = field(default=100, metadata=option("total epochs", lo=1))
    lr: float = field(default=1e-3, metadata=option(       # Adam, betas 0.5/0.999 as usual for GANs
        "generator learning rate (Adam)", lo=0, lo_open=True))
    lr_d: float = field(default=1e-4, metadata=option(     # slower, so that it does not win outright
        "discriminator learning rate", lo=0, lo_open=True))
    adv_weight: float = field(default=0.01, metadata=option(
        "weight of the adversarial loss beside the (normalised) Chamfer loss", lo=0))
    select_by: str = field(default="l1_chamfer", metadata=option(
        "best.pt by f (validation F@0.2 m, higher) or l1_chamfer (validation L1-Chamfer, lower)", choices=SELECT_BY))

    @classmethod
    def from_dict(cls, d: dict) -> "DeepPointTrainConfig":
        """The config stored in a checkpoint, old key ``model`` read as ``model_options``."""
        d = dict(d)
        if "model" in d:
            d["model_options"] = d.pop("model")
        return cls(**d)
