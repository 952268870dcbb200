"""Training settings, torch-free: :class:`TrainConfig` (MilliPCD) and :class:`RunConfig`, what every trainer
shares. Each field's metadata (:func:`millipcd.options.option`) makes its ``millipcd train --field-name``
option (:func:`millipcd.cli.config_options.add_config_options`), so that defaults, types and help live here only.

A config is stored in every checkpoint as plain JSON (``dataclasses.asdict``); the metadata is not.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from millipcd.model_config import CONFIGS, PRESETS, ModelConfig
from millipcd.options import option

DEFAULT_EPOCHS = {"paper": 700, "small": 100, "surface": 30, "surface_far": 30}
FREEZABLE = ("score", "extractor", "seed")
PRESET_NAMES = ("surface", "surface_far", "paper", "small")
SELECT_BY = ("f", "l1_chamfer")


def model_fields_help() -> str:
    """The fields ``--model-option`` can set, each decoder's own once: those every preset has, then by decoder."""
    shared = [f.name for f in dataclasses.fields(ModelConfig)]
    parts = [f"every MilliPCD preset: {', '.join(shared)}"]
    for decoder, cls in CONFIGS.items():
        presets = ", ".join(name for name in PRESET_NAMES if type(PRESETS[name]) is cls)
        own = ", ".join(f.name for f in dataclasses.fields(cls) if f.name not in shared)
        parts.append(f"the {decoder} decoder (--preset {presets}): {own}")
    return "; ".join(parts)


def check_select_by(select_by: str) -> None:
    if select_by not in SELECT_BY:
        raise ValueError(f"select_by must be 'f' or 'l1_chamfer', got {select_by!r}")


@dataclass
class RunConfig:
    """The settings every trainer shares (MilliPCD's :class:`TrainConfig` and DeepPoint's
    ``DeepPointTrainConfig`` subclass it and override the defaults that differ)."""

    epochs: int | None = field(default=100, metadata=option("total epochs", lo=1))
    batch_size: int = field(default=16, metadata=option("samples per step and process", lo=1))
    lr: float = field(default=1e-4, metadata=option("Adam learning rate", lo=0, lo_open=True))
    val_every: int = field(default=5, metadata=option("validate every N epochs", lo=1))
    seed: int = field(default=0, metadata=option("seed of every random draw of the run", lo=0))
    augment: bool = field(default=True, metadata=option("no rotation/translation augmentation", flag="--no-augment"))
    max_translation: float = field(default=0.2, metadata=option("augmentation: largest shift per axis [m]", lo=0))
    num_workers: int = field(default=0, metadata=option("data loader processes", flag="--workers", lo=0))
    model_options: dict = field(default_factory=dict, metadata=option(
        "override a field of the model's config (MilliPCD: of its --preset), e.g. children=32 or "
        "frame='\"centroid\"' (repeatable). "
        f"Fields of {model_fields_help()}; with --model deeppoint those of DeepPointConfig", flag="--model-option",
        metavar="FIELD=JSON"))
    select_by: str = field(default="f", metadata=option(
        "best.pt by f (validation F@0.2 m, higher) or l1_chamfer (validation L1-Chamfer, lower)", choices=SELECT_BY))

    def __post_init__(self):
        check_select_by(self.select_by)


@dataclass
class TrainConfig(RunConfig):
    """Training settings of MilliPCD (stored in checkpoints; a resumed run reuses them). The defaults are
    those of ``millipcd train``; :func:`millipcd.train.train` passes its own ``preset`` (default small)."""

    preset: str = field(default="surface", metadata=option(
        "network: surface (the local surface decoder), surface_far (the same with far children: the shipped "
        "weights 0.5.0), paper (the paper's network) or small (the paper's decoder at CPU size)", choices=PRESET_NAMES))
    epochs: int | None = field(default=None, metadata=option(
        "total epochs", lo=1, default_help="the preset's: " + ", ".join(f"{k} {v}" for k, v in DEFAULT_EPOCHS.items())))
    lr_step_epochs: int = field(default=100, metadata=option(
        "the learning rate is multiplied by --lr-gamma every this many epochs", lo=1))
    lr_gamma: float = field(default=0.5, metadata=option("learning rate decay factor", lo=0, lo_open=True))
    alpha: float = field(default=1.0, metadata=option("weight of the score loss", lo=0))
    beta: float = field(default=0.5, metadata=option("weight of the seed Chamfer loss", lo=0))
    emd_points: int = field(default=512, metadata=option("subsample size of the EMD matching", lo=1))
    score_target: str = field(default="exp", metadata=option(
        "score target of an input point at distance d from the ground truth (exp: exp(-d))",
        choices=("exp", "fractional", "normalised")))
    use_score: bool = field(default=True, metadata=option(
        "ablation: drop the score predictor", flag="--no-score-predictor"))
    freeze: tuple = field(default=(), metadata=option(
        "blocks of --init to keep fixed (fine-tuning)", choices=FREEZABLE))
    init: str | None = field(default=None, metadata=option(
        "start from this checkpoint's weights (fine-tuning)", metavar="CKPT"))

    def __post_init__(self):
        super().__post_init__()
        if self.epochs is None:
            self.epochs = DEFAULT_EPOCHS.get(self.preset, 100)
