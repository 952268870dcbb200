"""visible_points: occlusion by walls, field of view, range, key-pose grouping, and both ray engines agree."""

import numpy as np
import pytest
import trimesh

from scenes.visibility import _intersector, in_field_of_view, key_poses, unoccluded, visible_points


def pose(x, y, z, yaw_deg=0.0, pitch_deg=0.0):
    """world_T_radar [4, 4]: radar at (x, y, z) with its boresight (+x) turned by yaw about z, then pitch (up +)."""
    a, b = np.deg2rad(yaw_deg), np.deg2rad(pitch_deg)
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    Ry = np.array([[np.cos(b), 0, -np.sin(b)], [0, 1, 0], [np.sin(b), 0, np.cos(b)]])  # +pitch raises +x
    T = np.eye(4)
    T[:3, :3] = Rz @ Ry
    T[:3, 3] = [x, y, z]
    return T


# cabinet_behind_drywall: plasterboard wall x = 4.0..4.1, hidden cabinet front face at x = 4.15
IN_FRONT = [3.999, 1.75, 1.0]  # on the drywall's inner face
BEHIND = [4.15, 1.75, 1.0]  # on the hidden cabinet, behind the drywall
WEST = [0.001, 1.75, 1.0]  # on the west wall, behind a radar looking east


def test_point_behind_a_wall_is_hidden_and_in_front_is_visible(drywall):
    pts = np.array([IN_FRONT, BEHIND, WEST])
    m = visible_points(drywall, pose(2.0, 1.75, 1.0)[None], points=pts)
    assert m.tolist() == [True, False, False]  # WEST is outside the field of view
    m = visible_points(drywall, pose(2.0, 1.75, 1.0, yaw_deg=180)[None], points=pts)
    assert m.tolist() == [False, False, True]
    assert visible_points(drywall, pose(2.0, 1.75, 1.0)[None], max_range=1.5, points=pts).tolist() == [False] * 3


def test_field_of_view_edges():
    T = pose(0, 0, 0, yaw_deg=30, pitch_deg=10)
    # points at 2 m, azimuth/elevation relative to the boresight, built in the radar frame
    az = np.deg2rad([0, 59, 61, -59, -61, 0, 0, 0, 0])
    el = np.deg2rad([0, 0, 0, 0, 0, 29, 31, -29, -31])
    q = 2.0 * np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)
    world = q @ T[:3, :3].T + T[:3, 3]
    assert in_field_of_view(world, T, (60, 30), 10.0).tolist() == [True, True, False, True, False, True, False, True, False]
    assert in_field_of_view(world, T, (60, 30), 1.9).tolist() == [False] * 9
    behind = -q[:1]  # straight behind the radar
    assert not in_field_of_view(behind @ T[:3, :3].T, T, (60, 30), 10.0)[0]


def test_union_over_poses(drywall):
    pts = np.array([IN_FRONT, WEST])
    poses = np.stack([pose(2.0, 1.75, 1.0), pose(2.0, 1.75, 1.0, yaw_deg=180)])
    assert visible_points(drywall, poses, points=pts).tolist() == [True, True]


def test_key_poses():
    still = np.tile(pose(1, 1, 1), (50, 1, 1))
    assert key_poses(still).tolist() == [0]
    walk = np.stack([pose(0.011 * i, 0, 1) for i in range(100)])  # 1.1 cm per frame
    k = key_poses(walk, position_tolerance=0.05)
    assert np.all(np.diff(k) == 5) and k[0] == 0  # a new key pose once more than 5 cm away
    turn = np.stack([pose(0, 0, 1, yaw_deg=0.45 * i) for i in range(41)])  # 0.45 deg per frame
    assert np.all(np.diff(key_poses(turn, angle_tolerance_deg=2.0)) == 5)


def test_embree_and_pure_python_engines_agree(office):
    """The fast engine (if installed) gives the same occlusion as trimesh's reference ray-triangle engine."""
    mesh = office.mesh()
    fast = _intersector(mesh)
    if isinstance(fast, trimesh.ray.ray_triangle.RayMeshIntersector):
        pytest.skip("embreex not installed: only the reference engine is available")
    ref = trimesh.ray.ray_triangle.RayMeshIntersector(mesh)
    P, _ = office.ground_truth
    idx = np.random.default_rng(0).choice(len(P), 400, replace=False)
    pts = P[idx].astype(float)
    for origin in ([2.5, 2.0, 1.2], [1.0, 3.0, 1.6]):
        a = unoccluded(fast, np.array(origin), pts)
        b = unoccluded(ref, np.array(origin), pts)
        assert (a != b).sum() <= 2  # float32 (Embree) vs float64 at grazing edges
        assert 0.2 < a.mean() < 0.95  # both outcomes occur: the test can tell engines apart


def test_hand_held_scan_of_the_office(office):
    """A 15 s, 50 fps turn at 1.3 m in the middle of the office sees the walls around it, but not the top of the
    1.9 m cabinet (the cabinet's own front face is in the way) nor the ceiling (outside +-30 deg elevation
    except far away)."""
    pytest.importorskip("embreex", reason="750 poses x 3e5 points needs Embree (trimesh's pure engine: minutes)")
    F = 750
    t = np.linspace(0, 15, F)
    poses = np.stack([pose(2.5 + 0.3 * np.cos(0.4 * ti), 2.0 + 0.3 * np.sin(0.4 * ti), 1.3, yaw_deg=np.rad2deg(0.42 * ti))
                      for ti in t])
    P, _ = office.ground_truth
    m = visible_points(office, poses)
    assert m.shape == (len(P),) and m.dtype == bool
    assert 0.3 < m.mean() < 0.9
    walls = (P[:, 2] > 0.9) & (P[:, 2] < 1.7) & ((P[:, 0] < 0.001) | (P[:, 0] > 4.999) | (P[:, 1] < 0.001) | (P[:, 1] > 3.999))
    assert m[walls].mean() > 0.6
    # (a band of eps = 1 cm along the front and side edges counts as visible: the front face is hit within eps)
    cabinet_top = (np.abs(P[:, 2] - 1.9) < 1e-4) & (P[:, 0] > 3.41) & (P[:, 0] < 4.39) & (P[:, 1] > 3.50)
    assert cabinet_top.sum() > 500 and not m[cabinet_top].any()
    desk_top = (np.abs(P[:, 2] - 0.74) < 1e-4) & (P[:, 0] > 4.19)
    assert desk_top.sum() > 2000 and m[desk_top].mean() > 0.5
    ceiling = P[:, 2] > 2.99
    assert m[ceiling].mean() < m[walls].mean()


def test_a_remembered_occluder_decides_only_where_it_surely_blocks():
    """_still_occluded: a triangle across the segment blocks; one beside it, beyond the point, within the 1 cm
    tolerance of it, or hit within the margin of an edge does not decide (the ray is cast instead)."""
    from scenes.visibility import _still_occluded

    origin = np.zeros(3)
    point = np.array([[4.0, 0.0, 0.0]])

    def wall(x, y0=-1.0, z0=-1.0, size=2.0):   # a triangle in the plane x = const
        return np.array([[[x, y0, z0], [x, y0 + size, z0], [x, y0, z0 + size]]])

    assert _still_occluded(wall(2.0, -0.5, -0.5), origin, point, 0.01).tolist() == [True]
    assert _still_occluded(wall(2.0, 0.5, 0.5), origin, point, 0.01).tolist() == [False]       # beside the ray
    assert _still_occluded(wall(5.0, -0.5, -0.5), origin, point, 0.01).tolist() == [False]     # behind the point
    assert _still_occluded(wall(3.995, -0.5, -0.5), origin, point, 0.01).tolist() == [False]   # within eps of it
    assert _still_occluded(wall(2.0, -1e-6, -0.5), origin, point, 0.01).tolist() == [False]    # on an edge


def test_remembered_occluders_give_the_masks_of_a_ray_per_candidate(office):
    """visible_points (occluders remembered from pose to pose) equals casting a ray for every candidate at every
    key pose, on a hand-held turn through the office."""
    pytest.importorskip("embreex", reason="needs Embree for speed")
    from scenes.visibility import _intersector, in_field_of_view, key_poses, unoccluded

    t = np.linspace(0, 6, 300)
    poses = np.stack([pose(2.5 + 0.4 * np.cos(0.5 * ti), 2.0 + 0.4 * np.sin(0.5 * ti), 1.2 + 0.2 * np.sin(ti),
                           yaw_deg=np.rad2deg(0.6 * ti)) for ti in t])
    P32 = office.ground_truth[0]
    P = P32.astype(np.float64)
    inter = _intersector(office.mesh())
    ref = np.zeros(len(P), bool)
    for k in key_poses(poses):   # the field of view in float32, as visible_points tests it
        cand = np.flatnonzero(~ref & in_field_of_view(P32, poses[k], (60.0, 30.0), 10.0))
        ref[cand[unoccluded(inter, poses[k, :3, 3], P[cand])]] = True
    got = visible_points(office, poses)
    assert 0.2 < ref.mean() < 0.9
    np.testing.assert_array_equal(got, ref)
