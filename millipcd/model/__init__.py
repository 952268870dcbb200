"""The MilliPCD network (paper Section 4.3, Fig. 4): plain torch, batched ``[B, N, C]``, CPU or CUDA.

``MilliPCD(config)`` (a :class:`GlobalMilliPCD` for a :class:`GlobalConfig`, a :class:`LocalMilliPCD` for a
:class:`LocalConfig`), ``preset("surface"|"surface_far"|"paper"|"small", **overrides)``,
``load_checkpoint(path, device)`` → ``(model, config)``, ``model.reconstruct(points [B, N_in, 3])`` → dense
points (metres).
"""

from millipcd.model.checkpoint import load_checkpoint, read_checkpoint, save_checkpoint
from millipcd.model_config import (DECODERS, PRESETS, GlobalConfig, LocalConfig, ModelConfig, preset,
                                   upsampling_ratios)
from millipcd.model.network import GlobalMilliPCD, LocalMilliPCD, MilliPCD, normalise

__all__ = ["MilliPCD", "GlobalMilliPCD", "LocalMilliPCD", "ModelConfig", "GlobalConfig", "LocalConfig", "DECODERS",
           "PRESETS", "preset", "upsampling_ratios", "normalise", "load_checkpoint", "read_checkpoint",
           "save_checkpoint"]
