"""Per-patch evaluation of the paper's three methods (Table 6, Fig. 6): Traditional, DeepPoint, MilliPCD.

- Traditional: the patch's coarse ``input`` cloud itself (the imaging code's per-frame clouds merged over
  the patch, the paper's "non-coherent imaging"), gated to the ground truth's range: only the points within
  ``max_range`` (the dataset's ``--gt-max-range``) of a radar position of the patch, as any user would crop
  it. The ungated cloud is the extra row "Traditional (ungated)".
- DeepPoint (:mod:`millipcd.baselines.deeppoint`) and MilliPCD (:mod:`millipcd.model`): their output on
  that input.

Each (method's cloud, ground truth) pair is scored by :func:`millipcd.metrics.score_cloud`, the one metric
protocol of the project (whole scans too): precision, recall and F at 0.1, 0.2 and 0.3 m and L1-Chamfer
of the clouds as they are; the exact EMD (metres) of both brought to the ground truth's size (2048 points
in the paper's datasets) with :func:`millipcd.metrics.resample_to`, seeded by ``seed + patch index``. A
method that outputs no point for a patch scores P = R = F = 0 there and no L1-ChD / EMD (left out of their
statistics, counted in ``empty``). ``evaluate`` writes to its output folder:

    patches.csv        one row per patch: file, room, and per method <m>_l1_chamfer_m, <m>_emd_m,
                       <m>_precision_0.2, <m>_recall_0.2, <m>_f_0.2 (and at 0.1, 0.3 m), <m>_points
    results.json       medians / 90th percentiles / means per method and metric, the inputs used, and
                       ``per_patch``: the rows of patches.csv
    report.md          the Table 6 layout (median and 90th percentile of L1-ChD and EMD) and P/R/F
    cdf_l1_chamfer.png, cdf_emd.png, cdf_f_0.2.png   Fig. 6-style CDFs over patches
    gallery.png        a few patches: ground truth, then each method, from one viewpoint per patch

Modules, one job each: :mod:`~millipcd.evaluate.protocol` (``evaluate``, ``gate_patch_input``), :mod:`~millipcd.evaluate.methods` (the registry of methods: ``METHODS``, ``LABELS``,
``LEARNED``), :mod:`~millipcd.evaluate.report` (``table6``, ``prf_table``, ``report_markdown``,
``paired_difference``) and
:mod:`~millipcd.evaluate.plots` (``plot_cdf``, ``render_gallery``).
"""

from millipcd.evaluate.methods import EXTRA_METHODS, LABELS, LEARNED, METHODS, Method  # noqa: F401
from millipcd.evaluate.plots import plot_cdf, render_gallery  # noqa: F401
from millipcd.evaluate.protocol import evaluate, gate_patch_input  # noqa: F401
from millipcd.evaluate.report import (METRICS, PAPER, PRF, median_ratios, paired_difference, prf_table,  # noqa: F401
                                      report_markdown, table6)
