"""millipcd.reconstruct.visible_from_path: what the cloud's own first surfaces hide from the radar's path."""

import numpy as np

from millipcd.reconstruct import CullConfig, visible_from_path

CFG = CullConfig(pose_step=1)


def _wall(x=2.0, step=0.02):
    """float [N, 3]: a wall at ``x`` [m], 2 m wide and 1 m high around the radar's height."""
    y, z = np.meshgrid(np.arange(-1.0, 1.0, step), np.arange(-0.5, 0.5, step))
    return np.stack([np.full(y.size, x), y.ravel(), z.ravel()], 1)


def test_points_behind_the_wall_are_hidden_and_the_rest_is_kept():
    wall = _wall()
    rng = np.random.default_rng(0)
    behind = np.stack([rng.uniform(3.0, 4.0, 200), rng.uniform(-0.8, 0.8, 200), rng.uniform(-0.4, 0.4, 200)], 1)
    aside = np.array([[3.0, 3.0, 0.0], [3.5, -3.2, 0.2]])               # 45 deg off: nothing in front of them
    just_behind, far_behind = np.array([[2.2, 0.1, 0.0]]), np.array([[2.5, 0.1, 0.0]])   # margin 0.3 m
    xyz = np.concatenate([wall, behind, aside, just_behind, far_behind])
    keep = visible_from_path(xyz, np.zeros((1, 3)), CFG)
    n = len(wall)
    assert keep[:n].all()                                      # the wall itself
    assert not keep[n:n + 200].any()                           # everything behind it
    assert keep[n + 200:n + 202].all()                         # nothing in their way
    assert keep[-2] and not keep[-1]


def test_a_point_hidden_from_one_position_is_kept_when_another_sees_it():
    wall = _wall()
    target = np.array([[3.0, 0.0, 0.0]])
    xyz = np.concatenate([wall, target])
    assert not visible_from_path(xyz, np.zeros((1, 3)), CFG)[-1]
    assert visible_from_path(xyz, np.array([[0.0, 0.0, 0.0], [3.0, 3.0, 0.0]]), CFG)[-1]
    # pose_step: only every pose_step-th position is tried
    assert not visible_from_path(xyz, np.array([[0.0, 0.0, 0.0], [3.0, 3.0, 0.0]]), CullConfig(pose_step=2))[-1]


def test_a_few_scattered_points_hide_nothing():
    """A cell's first surface needs min_points points: four stray points in front of a far point leave it."""
    stray = np.array([[1.0, 0.0, 0.0], [1.2, 0.001, 0.0], [1.4, 0.0, 0.001], [1.6, 0.001, 0.001]])
    far = np.array([[3.0, 0.002, 0.002]])
    keep = visible_from_path(np.concatenate([stray, far]), np.zeros((1, 3)), CFG)
    assert keep.all()
    keep = visible_from_path(np.concatenate([stray, stray + [0.05, 0, 0], far]), np.zeros((1, 3)), CFG)
    assert not keep[-1] and keep[:8].all()                     # 9 in the cell: the 5th nearest is the surface
