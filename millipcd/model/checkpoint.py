"""Checkpoint files: a plain dict (loadable with ``torch.load(weights_only=True)``) holding the model
config, so that a checkpoint rebuilds its network without extra arguments."""

from __future__ import annotations

from pathlib import Path

import torch

from millipcd.model_config import ModelConfig
from millipcd.model.network import MilliPCD

CHECKPOINT_FORMAT = "millipcd-checkpoint"
CHECKPOINT_VERSION = 1


def save_checkpoint(path, model: MilliPCD, **extra) -> None:
    """Write ``{"format", "version", "model_config", "model", **extra}`` to ``path`` (atomically)."""
    path = Path(path)
    state = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
             "model_config": model.config.to_dict(), "model": model.state_dict(), **extra}
    save_atomic(path, state)


def save_atomic(path, state: dict) -> None:
    """torch.save to a temporary name, then rename: an interrupted save never leaves a truncated file."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(state, tmp)
    tmp.replace(path)


def read_checkpoint(path, device="cpu", fmt: str = CHECKPOINT_FORMAT, version: int = CHECKPOINT_VERSION,
                    kind: str = "MilliPCD") -> dict:
    """The raw checkpoint dict; ``FileNotFoundError``/``ValueError`` naming the file when unusable.
    ``fmt``/``version``/``kind`` let other models (the DeepPoint baseline) share the checks."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such checkpoint file")
    try:
        state = torch.load(path, map_location=device, weights_only=True)
    except Exception as e:  # torch raises many kinds, with paragraphs of text, for a truncated or foreign file
        raise ValueError(f"{path}: not a readable torch checkpoint ({_describe_unreadable(path, e)})") from None
    if not isinstance(state, dict) or state.get("format") != fmt:
        raise ValueError(f"{path}: not a {kind} checkpoint (no format '{fmt}')")
    if state.get("version") != version:
        raise ValueError(f"{path}: checkpoint version {state.get('version')} (this code reads {version})")
    return state


def _describe_unreadable(path: Path, e: Exception) -> str:
    """A few words on why torch could not read ``path`` (torch's own message runs to a paragraph)."""
    head = path.read_bytes()[:16] if path.stat().st_size else b""
    if not head:
        return "the file is empty"
    if head.startswith(b"PK\x03\x04"):
        return f"a zip archive that is truncated or damaged, or not torch's ({type(e).__name__})"
    if head.startswith(b"\x80"):
        return f"a pickle that weights-only loading refuses or that is damaged ({type(e).__name__})"
    return f"a torch checkpoint is a zip archive, this file starts with {head[:8]!r}"


def load_checkpoint(path, device="cpu") -> tuple[MilliPCD, ModelConfig]:
    """``(model in eval mode on device, its config)`` from a checkpoint written by training: the class of its
    decoder (``model_config["decoder"]``, :meth:`ModelConfig.from_dict`: a GlobalMilliPCD with a GlobalConfig
    or a LocalMilliPCD with a LocalConfig), from any version of the stored config."""
    return build_model(path, read_checkpoint(path, device), ModelConfig, MilliPCD, device)


def build_model(path, state: dict, config_cls, model_cls, device="cpu"):
    """``(model in eval mode on device, config)`` from a checkpoint dict read from ``path``; a one-line
    ValueError naming the file when the weights do not fit the stored config. Shared with DeepPoint."""
    try:
        config = config_cls.from_dict(state["model_config"])
        model = model_cls(config)
        model.load_state_dict(state["model"])
    except (KeyError, RuntimeError, TypeError) as e:
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]   # load_state_dict lists every key
        raise ValueError(f"{path}: checkpoint does not match its model config ({first[:300]})") from None
    return model.to(device).eval(), config
