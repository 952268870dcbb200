"""Baselines the paper compares MilliPCD with (Table 6).

- DeepPoint (Sun et al. 2021): :mod:`millipcd.baselines.deeppoint` (``DeepPoint``, ``DeepPointStep``,
  ``train_deeppoint``, ``load_deeppoint``); its training settings, torch-free (``millipcd train``'s
  options are made from them): :mod:`millipcd.baselines.deeppoint_config`.
- Traditional needs no model: it is the patch's coarse cloud itself (see :mod:`millipcd.evaluate`).

Nothing is imported here, so importing the training settings does not import torch.
"""
