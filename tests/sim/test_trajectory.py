"""Handheld trajectories: smooth, inside the room, the hand's ranges, deterministic."""

import numpy as np
import pytest

from millipcd.capture import check_pose
from scenes import load as load_room
from sim.trajectory import HandheldStyle, PoseErrorModel, handheld_trajectory, rotation_zyx


@pytest.fixture(scope="module")
def room(box_room):
    return load_room(box_room)


def test_rotation_convention():
    R = rotation_zyx(np.radians(90), 0.0, 0.0)
    assert np.allclose(R @ [1, 0, 0], [0, 1, 0])        # yaw 90: boresight to world +y
    R = rotation_zyx(0.0, np.radians(30), 0.0)
    assert R[2, 0] == pytest.approx(0.5)                # positive pitch: boresight up
    assert np.allclose(R.T @ R, np.eye(3))


def test_trajectory_is_plausible_and_deterministic(room):
    style = HandheldStyle()
    tr = handheld_trajectory(room, seconds=20, fps=50, seed=7, style=style)
    assert len(tr) == 1000 and np.allclose(np.diff(tr.t), 0.02)
    check_pose(tr.world_T_radar)
    p = tr.world_T_radar[:, :3, 3]
    lo, hi = room.bounds
    assert np.all(p >= lo) and np.all(p <= hi)                               # inside the room
    assert p[:, 2].min() >= 1.0 - 0.01 and p[:, 2].max() <= 1.6 + 0.01       # hand height
    speed = np.linalg.norm(tr.velocity[:, :2], axis=1)
    assert speed.max() < 1.2 + style.reach * 3.0      # walking speed plus hand swing from turning
    assert 0.2 < speed.mean() < 1.2
    # continuous velocity: without the hand's tremor, accelerations stay those of walking and turning
    calm = handheld_trajectory(room, seconds=20, fps=50, seed=7, style=HandheldStyle(tremor_m=0, tremor_deg=0))
    acc = np.linalg.norm(np.diff(calm.velocity, axis=0), axis=1) * 50
    assert acc.max() < 5.0
    assert np.abs(calm.world_T_radar[:, :3, 3] - tr.world_T_radar[:, :3, 3]).max() < 0.01   # tremor is mm
    # yaw sweeps around the walking direction, within +-40 deg (+ tremor)
    heading = np.arctan2(tr.velocity[:, 1], tr.velocity[:, 0])
    yaw = np.arctan2(tr.world_T_radar[:, 1, 0], tr.world_T_radar[:, 0, 0])
    walking = speed > 0.3
    dyaw = np.degrees(np.angle(np.exp(1j * (yaw - heading))))[walking]
    assert np.percentile(np.abs(dyaw), 95) < 50 and np.abs(dyaw).max() > 10
    again = handheld_trajectory(room, seconds=20, fps=50, seed=7, style=style)
    assert np.array_equal(again.world_T_radar, tr.world_T_radar)
    other = handheld_trajectory(room, seconds=20, fps=50, seed=8, style=style)
    assert not np.allclose(other.world_T_radar, tr.world_T_radar)


def test_pose_error_model_drifts_slowly(room):
    model = PoseErrorModel(drift_m_per_sqrt_s=0.01, jitter_m=0.002)
    tr = handheld_trajectory(room, seconds=30, fps=50, seed=1, pose_error=model)
    check_pose(tr.recorded_T_radar)
    err = np.linalg.norm(tr.recorded_T_radar[:, :3, 3] - tr.world_T_radar[:, :3, 3], axis=1)
    assert 0.001 < err[:50].mean() < 0.02          # jitter-sized at the start
    assert err.max() < 0.3                         # drift stays phone-like
    assert np.array_equal(tr.world_T_radar, handheld_trajectory(room, seconds=30, fps=50, seed=1).world_T_radar)


def test_wall_scan_faces_its_wall():
    import scenes
    from sim.trajectory import wall_scan_trajectory

    room = scenes.builtin("cabinet_behind_drywall")          # wall 1: the east wall, x = 4.0 m
    traj = wall_scan_trajectory(room, 1, 4.0, 50.0, seed=2)
    pos = traj.world_T_radar[:, :3, 3]
    assert np.allclose(pos[:, 0], 2.0) and np.all((pos[:, 1] > 0.5) & (pos[:, 1] < 3.0))
    assert abs(pos[0, 1] - 1.75) < 1e-6                       # starts at the wall's middle
    assert np.all(traj.world_T_radar[:, 0, 0] > np.cos(np.radians(12)))   # boresight on +x within the sway
    assert np.max(np.linalg.norm(traj.velocity, axis=1)) < 0.4


def test_a_narrow_room_whose_walk_doubles_back():
    """Style-B room of dataset seed 0, index 0 (10.4 x 1.9 m): its waypoint walk fell back to a random free
    point that was the last one again (the spline through a zero-length segment failed: "x must be strictly
    increasing"); the natural spline then left the room where the walk doubled back (a third of the frames),
    and the hand jumped 0.4 m in a frame where the heading reversed."""
    import scenes
    from millipcd.workflows.dataset import room_seed

    seed = room_seed(0, 0)
    room = scenes.generate(seed, style="B")
    traj = handheld_trajectory(room, 10.0, 50.0, seed)
    assert len(traj) == 500 and np.isfinite(traj.world_T_radar).all()
    from scenes.geometry import points_in_polygon

    assert points_in_polygon(traj.world_T_radar[:, :2, 3], room.floor_polygon).all()
    steps = np.linalg.norm(np.diff(traj.world_T_radar[:, :3, 3], axis=0), axis=1)
    assert steps.max() < 2.0 / 50   # at most 2 m/s


def test_height_range_places_the_radar_and_rejects_a_band_it_cannot_hold(room):
    low = handheld_trajectory(room, seconds=10, fps=50, seed=3, style=HandheldStyle(height_range=(0.5, 0.8)))
    z = low.world_T_radar[:, 2, 3]
    assert z.min() >= 0.5 - 0.01 and z.max() <= 0.8 + 0.01
    assert HandheldStyle(height_range=[0.5, 1.8]).height_range == (0.5, 1.8)   # JSON lists become the tuple
    for bad in ((1.0,), (0.05, 1.0), (1.0, 1.1)):
        with pytest.raises(ValueError, match="height_range"):
            HandheldStyle(height_range=bad)


def test_dataset_build_passes_the_height_band_to_the_simulator():
    from millipcd.workflows.dataset import BuildConfig, sim_config

    cfg = BuildConfig.from_dict({**BuildConfig().to_dict(), "sim": {"style": {"height_range": [0.5, 1.8]}}})
    assert sim_config(cfg, seed=1).style.height_range == (0.5, 1.8)
