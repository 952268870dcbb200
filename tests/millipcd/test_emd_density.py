"""benchmarks/emd_density.py: thinning and the per-patch rows against known answers."""

import sys

import numpy as np
import pytest

from tests.conftest import load_script

@pytest.fixture
def bench(monkeypatch):
    monkeypatch.setattr(sys, "path", list(sys.path))      # the benchmark puts benchmarks/ first on the path
    return load_script("benchmarks/emd_density.py")


def _square(step: float, side: float = 1.0) -> np.ndarray:
    g = np.arange(0.0, side, step) + step / 2
    x, y = np.meshgrid(g, g)
    return np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1)


def test_thinning_keeps_one_point_per_voxel(bench):
    pts = _square(0.01, 0.1)                       # 100 points on a 10 cm square
    assert len(bench.thin(pts, 0.05)) == 4
    assert len(bench.thin(pts, 0.2)) == 1


class _Piled:
    """A 'network' that returns the truth plus every point of one corner 20 times over: full coverage, the
    density piled up where a radar would have passed close."""

    def __init__(self, gt):
        corner = gt[(gt[:, 0] < 0.2) & (gt[:, 1] < 0.2)]
        self.out = np.concatenate([gt] + [corner] * 20)
        self.seen = []

    def reconstruct(self, x, intensity=None):     # as MilliPCD.reconstruct: one cloud for [N, 3], a list for [B, N, 3]
        self.seen.append(np.asarray(x))
        return self.out if np.ndim(x) == 2 else [self.out]


def test_a_piled_up_cloud_scores_by_its_density_not_its_coverage(bench):
    gt = _square(0.02)                             # 2500 points evenly on 1 m x 1 m
    row = bench.patch_row(gt[:64], np.ones(64, np.float32), gt, _Piled(gt), n=256, voxels=[0.05])
    assert row["net_f"] == pytest.approx(1.0)      # every point on the truth, all of it covered
    assert row["covered"] == pytest.approx(row["truth_self"], abs=0.03)   # coverage alone: the noise floor
    assert row["net"] > 3 * row["covered"]         # the pile (most of the resample sits in one corner)
    assert row[f"thin_{0.05}"] < 0.5 * row["net"]  # thinned, the density is even again


def test_reconstruct_even_thins_the_input_and_the_output_and_evens_the_emd(bench):
    from millipcd.pointcloud import voxel_first

    gt = _square(0.02)
    net = _Piled(gt)
    row = bench.patch_row(gt[::5], np.ones(len(gt[::5]), np.float32), gt, net, n=256, voxels=[], evens=[0.05])
    given = net.seen[-1]                           # what reconstruct_even fed the network: one point per 10 cm cube
    assert len(given) == len(voxel_first(gt[::5], 0.1)) == 100
    assert row["even_0.05_f"] == pytest.approx(1.0)
    assert row["even_0.05"] < 0.5 * row["net"]
    from millipcd.reconstruct import reconstruct_even

    out = reconstruct_even(net, gt[::5], np.ones(len(gt[::5])), 0.05)
    assert len(out) == 400 and len(voxel_first(out, 0.05)) == 400     # one point per 5 cm cube of the 1 m square
