"""Pose import and radar-frame synchronisation against an analytic handheld trajectory."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hardware.poses import (ARCORE_CAMERA_TO_BODY, ARCORE_WORLD_TO_WORLD, load_extrinsic,
                            read_poses, synchronise, write_tum)
from tests.hardware.motion import trajectory


def errors(A, B):
    """(max position error [m], max rotation error [deg]) between pose stacks."""
    dp = np.linalg.norm(A[:, :3, 3] - B[:, :3, 3], axis=1).max()
    dr = Rotation.from_matrix(np.swapaxes(A[:, :3, :3], 1, 2) @ B[:, :3, :3]).magnitude().max()
    return dp, np.degrees(dr)


EXTRINSIC = {"rotation_deg": [0, -10, 180], "translation": [0.02, -0.05, 0.08]}


def test_tum_sync_matches_analytic_trajectory(tmp_path):
    t_phone = np.arange(0, 20, 1 / 30) + 1000.0                       # 30 Hz phone clock
    write_tum(tmp_path / "poses.txt", t_phone, trajectory(t_phone - 1000.0))
    track = read_poses(tmp_path / "poses.txt")
    t_radar = 5.0 + np.arange(1100) * 0.02                            # 50 frames/s, 22 s: runs past the poses
    offset = 5.0 - 1000.0 - 0.5                                        # radar started 0.5 s after the phone
    sync = synchronise(track, t_radar, phone_T_radar=EXTRINSIC, clock_offset=offset)
    t_kept = t_radar[sync.keep] - offset - 1000.0
    assert sync.dropped_before == 0 and sync.dropped_after == 1100 - sync.keep.sum()
    assert t_kept[-1] <= t_phone[-1] - 1000.0 + 1e-9 and sync.keep.sum() == 974  # 0.5 + 973 * 0.02 <= 19.967
    truth = trajectory(t_kept) @ load_extrinsic(EXTRINSIC)
    dp, dr = errors(sync.world_T_radar, truth)
    assert dp < 1e-3 and dr < 0.1, (dp, dr)
    # a clock offset 0.1 s (5 frames) off shifts the poses by 5 frames: the check above can fail
    wrong = synchronise(track, t_radar, phone_T_radar=EXTRINSIC, clock_offset=offset + 0.1)
    assert errors(wrong.world_T_radar[5:905], truth[:900])[0] < 1e-3
    assert errors(wrong.world_T_radar[:900], truth[:900])[0] > 0.02


def test_arcore_csv_conversion(tmp_path):
    t = np.arange(0, 10, 1 / 30)
    world_T_body = trajectory(t)
    # express the same motion as ARCore would: y-up world, OpenGL camera
    R_ar = ARCORE_WORLD_TO_WORLD.T @ world_T_body[:, :3, :3] @ ARCORE_CAMERA_TO_BODY
    p_ar = world_T_body[:, :3, 3] @ ARCORE_WORLD_TO_WORLD
    q = Rotation.from_matrix(R_ar).as_quat()
    rows = np.column_stack([(t * 1e9).astype(np.int64), p_ar, q])
    lines = ["timestamp_ns,tx,ty,tz,qx,qy,qz,qw"] + [",".join([str(int(r[0]))] + [f"{v:.10f}" for v in r[1:]]) for r in rows]
    (tmp_path / "arcore.csv").write_text("\n".join(lines) + "\n")
    track = read_poses(tmp_path / "arcore.csv")
    np.testing.assert_allclose(track.t, t, atol=1e-9)
    dp, dr = errors(track.world_T_phone, world_T_body)
    assert dp < 1e-6 and dr < 1e-4
    # the camera looks along body +x: at t=0 the yaw is 90 deg, so the view direction is world +y
    cam_view_world = ARCORE_WORLD_TO_WORLD @ R_ar[0] @ [0, 0, -1]
    np.testing.assert_allclose(cam_view_world, world_T_body[0, :3, :3] @ [1, 0, 0], atol=1e-9)
    assert abs(world_T_body[0, :3, :3] @ [1, 0, 0] @ [0, 1, 0]) > 0.97


def test_default_offset_aligns_starts_and_drops_before(tmp_path):
    t_phone = np.arange(0, 5, 0.05)
    write_tum(tmp_path / "p.txt", t_phone, trajectory(t_phone))
    track = read_poses(tmp_path / "p.txt", "tum")
    sync = synchronise(track, np.arange(100) * 0.02)
    assert sync.clock_offset == 0 and sync.keep.all()
    sync = synchronise(track, np.arange(300) * 0.02, clock_offset=1.0)  # phone starts 1 s after the radar
    # phone times -1 .. 4.98 s against poses 0 .. 4.95 s
    assert sync.dropped_before == 50 and sync.dropped_after == 2 and sync.keep.sum() == 248


@pytest.mark.parametrize("text,message", [
    ("0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n", r"p.txt: timestamps not strictly increasing at pose 2"),
    ("0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0\n", r"p.txt:2: expected 8 values"),
    ("0 0 0 0 0 0 0 1 7 8\n", r"p.txt:1: expected 8 values .* got 10"),
    ("0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 2\n3 0 0 0 0 0 0 1\n", r"p.txt: pose 3 has a quaternion of norm 2"),
    ("0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n", r"p.txt: 2 poses; at least 4"),
    ("t,x\n1,2\n", r"p.txt: header has no y column"),
])
def test_bad_pose_files(tmp_path, text, message):
    (tmp_path / "p.txt").write_text(text)
    with pytest.raises(ValueError, match=message):
        read_poses(tmp_path / "p.txt")


def test_extrinsic_forms(tmp_path):
    T = load_extrinsic('{"rotation_deg": [0, 0, 90], "translation": [0.1, 0, 0]}')
    np.testing.assert_allclose(T[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    (tmp_path / "e.json").write_text('{"phone_T_radar": %s}' % T.tolist())
    np.testing.assert_allclose(load_extrinsic(tmp_path / "e.json"), T)
    with pytest.raises(ValueError, match="not rigid"):
        load_extrinsic(np.diag([2.0, 1, 1, 1]))


def test_tum_with_node_ids(tmp_path):
    t = np.arange(0, 1, 0.1)
    T = trajectory(t)
    q = Rotation.from_matrix(T[:, :3, :3]).as_quat()
    rows = np.column_stack([t, T[:, :3, 3], q, np.arange(len(t)) + 100])  # RTAB-Map "RGBD-SLAM + ID"
    np.savetxt(tmp_path / "ids.txt", rows, fmt="%.12f")
    track = read_poses(tmp_path / "ids.txt")
    assert errors(track.world_T_phone, T)[0] < 1e-9
