"""The methods an evaluation compares (the paper's Table 6): a registry, so that the protocol has no
special case for any model. Traditional needs no model (the patch's coarse cloud, range-gated); each
learned method names how to load its checkpoint and whether its ``reconstruct`` reads the input's
intensities. Adding a model = one :class:`Method` in ``LEARNED``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


def _load_deeppoint(path, device):
    from millipcd.baselines.deeppoint import load_deeppoint

    return load_deeppoint(path, device)[0]


def _load_millipcd(path, device):
    from millipcd.model import load_checkpoint

    return load_checkpoint(path, device)[0]


@dataclass(frozen=True)
class Method:
    """A learned method: ``load(checkpoint, device) -> model`` with ``reconstruct(x [B, N, 3] numpy)``
    (and ``intensity=`` when ``reads_intensity``)."""

    name: str
    label: str
    load: Callable
    reads_intensity: bool = False


# "millipcd" is whatever MilliPCD checkpoint is given (``millipcd evaluate --checkpoint``); "millipcd_local" is a
# second MilliPCD column for a comparison of the two decoders (``millipcd study``: "millipcd" the paper's global
# decoder, "millipcd_local" the shipped local one).
LEARNED = {"deeppoint": Method("deeppoint", "DeepPoint", _load_deeppoint),
           "millipcd": Method("millipcd", "MilliPCD", _load_millipcd, reads_intensity=True),
           "millipcd_local": Method("millipcd_local", "MilliPCD local", _load_millipcd, reads_intensity=True)}
METHODS = ("traditional", *LEARNED)         # the columns of Table 6, in its order
TABLE6 = ("traditional", "deeppoint", "millipcd")   # the paper's columns: always in the table ("—" if absent)
EXTRA_METHODS = ("traditional_ungated",)   # rows of the P/R/F table, not of Table 6
LABELS = {"traditional": "Traditional", **{m.name: m.label for m in LEARNED.values()},
          "traditional_ungated": "Traditional (ungated)"}


def load_models(checkpoints: dict, device) -> dict:
    """{method name: model} of the learned methods whose checkpoint (``checkpoints[name]``) is not None."""
    return {name: LEARNED[name].load(path, device) for name, path in checkpoints.items() if path is not None}


def predict(name: str, model, inputs: list[np.ndarray], batch_size: int, intensities=None) -> list[np.ndarray]:
    """Method ``name``'s outputs (float32 [N_out, 3] each) for coarse clouds of equal size, in batches (with
    their intensities [N] for a method that reads them)."""
    reads = LEARNED[name].reads_intensity and intensities is not None
    out = []
    for i in range(0, len(inputs), batch_size):
        x = np.stack(inputs[i:i + batch_size])
        out += list(model.reconstruct(x, intensity=np.stack(intensities[i:i + batch_size])) if reads
                    else model.reconstruct(x))
    return out
