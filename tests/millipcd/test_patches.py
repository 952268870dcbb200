"""Patches of a capture (analytic reflectors: fast) and fusion of patch outputs."""

import numpy as np
import pytest

from millipcd.imaging import image_capture
from millipcd.patches import PatchConfig, make_patches, patch_windows, sample_indices
from millipcd.radar import IWR6843ISK
from millipcd.reconstruct import fuse_patches
from millipcd.testing.synthetic import look_at, write_point_target_capture

RADAR = IWR6843ISK.replace(num_loops=1)


def test_windows():
    assert patch_windows(1000, 250) == [(0, 250), (250, 500), (500, 750), (750, 1000)]
    assert patch_windows(1000, 500, 250) == [(0, 500), (250, 750), (500, 1000)]
    assert patch_windows(100, 250) == [(0, 100)]
    assert patch_windows(400, 250, 125) == [(0, 250), (125, 375), (150, 400)]   # the tail is not left out
    assert patch_windows(0, 250) == []


def test_sampling_rule():
    rng = np.random.default_rng(0)
    idx = sample_indices(10, 4, rng)
    assert len(idx) == 4 and len(set(idx)) == 4
    idx = sample_indices(3, 8, rng)
    assert len(idx) == 8 and set(idx) == {0, 1, 2} and list(idx[:3]) == [0, 1, 2]


@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    """A radar walking along +y looking along +x at reflectors on a wall at x = 4, for 60 frames: the first
    half sees only y < 1, the second half only y > 1 (field of view +-20 deg used for ground truth)."""
    wall = np.stack(np.meshgrid([4.0], np.linspace(-2, 4, 25), np.linspace(0.6, 1.8, 4), indexing="ij"), -1).reshape(-1, 3)
    poses = np.stack([look_at([0.5, y, 1.2], [4.0, y, 1.2]) for y in np.linspace(-0.5, 2.5, 60)])
    path = tmp_path_factory.mktemp("patches") / "wall.capture.h5"
    write_point_target_capture(path, RADAR, wall, poses, noise_std=1e-3, seed=1, pattern_exponent=2)
    return path, wall, poses


def _fov_visible(gt, half_deg=20.0):
    def visible(poses):
        mask = np.zeros(len(gt), bool)
        for T in poses:
            q = (gt - T[:3, 3]) @ T[:3, :3]
            mask |= np.abs(np.degrees(np.arctan2(q[:, 1], q[:, 0]))) <= half_deg
        return mask
    return visible


def test_patches_have_configured_sizes_and_only_visible_ground_truth(scan):
    path, wall, poses = scan
    coarse = image_capture(path, progress=False)
    cfg = PatchConfig(poses=30, input_points=128, output_points=64, min_input_points=8)
    patches = list(make_patches(coarse, poses, wall.astype(np.float32), _fov_visible(wall), cfg, seed=3))
    assert [k for k, _ in patches] == [0, 1]
    for k, p in patches:
        a, b = p.frames
        assert p.input.shape == (128, 3) and p.gt.shape == (64, 3) and p.input_intensity.shape == (128,)
        np.testing.assert_allclose(p.origin, poses[a:b, :3, 3].mean(0))
        world_gt = p.gt + p.origin
        ys = poses[a:b, 1, 3]
        reach = np.tan(np.radians(20)) * 3.5 + 1e-3
        assert world_gt[:, 1].min() >= ys.min() - reach and world_gt[:, 1].max() <= ys.max() + reach
        assert p.visible_points < len(wall)
        # coarse points of the patch come from its own frames: near the part of the wall it faced
        assert np.median(np.abs(p.input[:, 0] + p.origin[0] - 4.0)) < 0.15
    # the two halves see different parts of the wall
    assert patches[0][1].gt[:, 1].mean() + patches[0][1].origin[1] < patches[1][1].gt[:, 1].mean() + patches[1][1].origin[1]


def test_same_seed_same_patches(scan):
    path, wall, poses = scan
    coarse = image_capture(path, progress=False)
    cfg = PatchConfig(poses=30, input_points=128, output_points=64, min_input_points=8)
    a = [p for _, p in make_patches(coarse, poses, wall, _fov_visible(wall), cfg, seed=5)]
    b = [p for _, p in make_patches(coarse, poses, wall, _fov_visible(wall), cfg, seed=5)]
    c = [p for _, p in make_patches(coarse, poses, wall, _fov_visible(wall), cfg, seed=6)]
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.input, y.input)
        np.testing.assert_array_equal(x.gt, y.gt)
    assert not np.array_equal(a[0].input, c[0].input)


def test_sparse_patches_are_skipped_and_reported(scan):
    path, wall, poses = scan
    coarse = image_capture(path, progress=False)
    skipped = []
    cfg = PatchConfig(poses=30, min_input_points=10 ** 6)
    assert list(make_patches(coarse, poses, wall, None, cfg, skipped=skipped)) == []
    assert len(skipped) == 2 and "coarse points" in skipped[0][2]


def test_fusion_averages_overlaps_and_drops_unconfirmed_points():
    rng = np.random.default_rng(0)
    plane = np.c_[rng.uniform(0, 2, 2000), rng.uniform(0, 2, 2000), np.zeros(2000)]
    a = plane + rng.normal(0, 0.005, plane.shape)
    b = plane + rng.normal(0, 0.005, plane.shape)
    ghost = np.array([[1.0, 1.0, 0.8]])                      # seen by both patches' poses, only in a
    from millipcd.testing.synthetic import look_at

    view = np.stack([look_at([1.0, 1.0, 3.0], [1.0, 1.01, 0.0])])     # both patches looked down on the plane
    from millipcd.reconstruct import FuseConfig

    fused = fuse_patches([np.r_[a, ghost], b], [view, view], FuseConfig(min_support=2))
    assert np.abs(fused.xyz[:, 2]).max() < 0.05               # the ghost is gone
    # the default asks for no confirmation (it cost the local decoder's fused scans more recall than it saved)
    assert np.abs(fuse_patches([np.r_[a, ghost], b], [view, view]).xyz[:, 2]).max() == pytest.approx(0.8)
    assert len(fused) < len(a) + len(b)                       # overlaps merged
    assert fused.xyz[:, :2].min() < 0.05 and fused.xyz[:, :2].max() > 1.95   # the whole plane survives
    assert fused.attributes["support"].min() == 2


def test_fusion_keeps_what_only_one_patch_could_see():
    from millipcd.testing.synthetic import look_at

    left = np.c_[np.random.default_rng(1).uniform(-3, -2, (300, 1)), np.zeros((300, 1)), np.zeros((300, 1))]
    right = -left
    views = [np.stack([look_at([-2.5, -2.0, 0.0], [-2.5, 0, 0])]), np.stack([look_at([2.5, -2.0, 0.0], [2.5, 0, 0])])]
    # each patch's points are outside the other's field of view (fov +-20 deg): nothing to confirm, all kept
    fused = fuse_patches([left, right], views, fov=(20, 20))
    assert (fused.xyz[:, 0] < 0).sum() > 0 and (fused.xyz[:, 0] > 0).sum() > 0
