"""Pretrained weights shipped inside the package (see MODEL_CARD.md beside this file)."""

from __future__ import annotations

from pathlib import Path

WEIGHTS_DIR = Path(__file__).resolve().parent
DEFAULT = "millipcd_surface_sim_AB.pt"


def default_checkpoint() -> Path:
    """Path of the shipped MilliPCD checkpoint; a one-line error if the package has none."""
    path = WEIGHTS_DIR / DEFAULT
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no shipped weights in this install; pass --checkpoint "
                                "(train one with `millipcd train`)")
    return path


def patch_settings(checkpoint) -> dict:
    """How a checkpoint's training patches were cut, for inference on a whole scan: ``poses`` (frames per
    patch, default 750) and ``input_max_range`` ([m] or None: coarse points within that distance of a
    pose). From the packed ``dataset`` entry, or for a training checkpoint from its dataset folder."""
    import json

    from millipcd.model.checkpoint import read_checkpoint

    state = read_checkpoint(checkpoint)
    d = dict(state.get("dataset") or {})
    if not d and state.get("data_dir") and (Path(state["data_dir"]) / "dataset.json").is_file():
        m = json.loads((Path(state["data_dir"]) / "dataset.json").read_text())
        d = {"poses": m.get("poses"), "input_max_range": ((m.get("build") or {}).get("patch") or {}).get("input_max_range")}
    return {"poses": d.get("poses") or 750, "input_max_range": d.get("input_max_range")}


def pack(src, dst, data_dir=None, model_options: dict | None = None, **card) -> Path:
    """Write a shipping copy of training checkpoint ``src`` to ``dst``: model and config only (no optimiser
    state, so a few MB), plus what inference needs to know about the training data (``dataset``: poses per
    patch, point counts, style, manifest hash) and any ``card`` items (version, metrics).
    ``model_options``: inference settings of the model config to ship instead of the trained ones (e.g.
    ``{"keep_threshold": 0.7}``); a field that would change the weights' shapes is an error."""
    import json

    import torch

    from millipcd.model.checkpoint import read_checkpoint

    state = read_checkpoint(src)
    keep = {k: state[k] for k in ("format", "version", "model_config", "model", "epoch", "train_config",
                                  "dataset_hash", "best_val_l1_chamfer", "best_val_f", "best_epoch") if k in state}
    if model_options:
        from millipcd.model import MilliPCD, ModelConfig

        config = ModelConfig.from_dict(keep["model_config"]).replace(**model_options)   # a field of its decoder
        keep["model_config"] = config.to_dict()
        shipped = MilliPCD(config).state_dict()
        if {k: v.shape for k, v in shipped.items()} != {k: v.shape for k, v in state["model"].items()}:
            raise ValueError(f"{src}: model_options {model_options} change the network's weights, not only inference")
    if data_dir is not None:
        m = json.loads((Path(data_dir) / "dataset.json").read_text())
        keep["dataset"] = {"poses": m.get("poses"), "input_points": m.get("input_points"),
                           "output_points": m.get("output_points"), "style": (m.get("build") or {}).get("style"),
                           "rooms": len(m.get("rooms", [])), "counts": m.get("counts"),
                           "input_max_range": ((m.get("build") or {}).get("patch") or {}).get("input_max_range"),
                           "max_range": ((m.get("build") or {}).get("patch") or {}).get("max_range")}
    keep.update(card)
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    torch.save(keep, dst)
    return dst
