"""The evaluation's figures: Fig. 6-style CDFs over patches and a gallery of clouds (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from millipcd.evaluate.methods import LABELS
from millipcd.metrics import empirical_cdf


def plot_cdf(values: dict, xlabel: str, path, xlim=None) -> Path:
    """Fig. 6-style CDF: one step curve per method over ``values: method -> per-patch values``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    for m, v in values.items():
        x, F = empirical_cdf(v)
        ax.step(np.concatenate([[0.0], x]), np.concatenate([[0.0], F]), where="post", label=LABELS.get(m, m))
    ax.set_xlabel(xlabel)
    ax.set_ylabel("CDF")
    ax.set_ylim(0, 1.02)
    ax.set_xlim(*(xlim or (0, None)))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def render_gallery(patches: list[dict], titles: list[str], path, max_points: int = 4096,
                   elev: float = 28.0, azim: float = -60.0) -> Path:
    """One row per patch, one column per cloud (``name -> float [N, 3]`` m, patch frame), all clouds of a
    row drawn with the same camera and axis limits (those of the row's ground truth)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = list(patches[0])
    fig = plt.figure(figsize=(3.2 * len(cols), 3.0 * len(patches)))
    for r, clouds in enumerate(patches):
        ref = np.asarray(clouds[cols[0]])
        lo, hi = np.percentile(ref, 1, axis=0), np.percentile(ref, 99, axis=0)
        pad = 0.1 * (hi - lo).max() + 1e-3
        lo, hi = lo - pad, hi + pad
        for c, name in enumerate(cols):
            xyz = np.asarray(clouds[name]).reshape(-1, 3)
            n_total = len(xyz)
            outside = int((~np.all((xyz >= lo) & (xyz <= hi), axis=1)).sum())   # cropped by the shared limits
            if len(xyz) > max_points:
                xyz = xyz[np.random.default_rng(c).choice(len(xyz), max_points, replace=False)]
            ax = fig.add_subplot(len(patches), len(cols), r * len(cols) + c + 1, projection="3d")
            ax.scatter(xyz[:, 0], xyz[:, 1], xyz[:, 2], c=xyz[:, 2], cmap="viridis", vmin=lo[2], vmax=hi[2],
                       s=2.5, linewidths=0)
            ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]))
            ax.set_box_aspect(hi - lo)
            ax.view_init(elev=elev, azim=azim)
            ax.tick_params(labelsize=5)
            ax.set_title(f"{name}\n{n_total:,} points" + (f" ({outside:,} outside view)" if outside else ""),
                         fontsize=8)
            if c == 0:
                ax.text2D(-0.05, 0.5, titles[r], transform=ax.transAxes, rotation=90, va="center", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
