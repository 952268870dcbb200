"""The layout stage on analytic rooms: a box room's walls sampled as points, a radar carried through it."""

import numpy as np
import pytest

from millipcd.layout import LayoutConfig, add_layout, estimate_heights, plane_points

FLOOR, CEILING = 0.0, 2.8      # [m]
BOX = (0.0, 6.0, 0.0, 5.0)     # [m] x0, x1, y0, y1


def box_walls(spacing=0.05, floor=FLOOR, ceiling=CEILING):
    """float [N, 3]: the four walls of the box room, floor to ceiling, on a grid of ``spacing`` [m]."""
    x0, x1, y0, y1 = BOX
    z = np.arange(floor, ceiling + 1e-9, spacing)
    pts = []
    for a, b, fixed, axis in ((x0, x1, y0, 0), (x0, x1, y1, 0), (y0, y1, x0, 1), (y0, y1, x1, 1)):
        s = np.arange(a, b + 1e-9, spacing)
        S, Z = np.meshgrid(s, z, indexing="ij")
        F = np.full_like(S, fixed)
        pts.append(np.stack([S, F, Z] if axis == 0 else [F, S, Z], -1).reshape(-1, 3))
    return np.concatenate(pts)


def poses(height=1.3, pitch_deg=0.0, n=12):
    """float [n, 4, 4] world_T_radar: walking along y = 2.5 from x = 1 to 3, looking along +x (tilted up by
    ``pitch_deg``)."""
    p = np.radians(pitch_deg)
    R = np.array([[np.cos(p), 0, -np.sin(p)], [0, 1, 0], [np.sin(p), 0, np.cos(p)]])   # boresight +x, pitched up
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = np.column_stack([np.linspace(1, 3, n), np.full(n, 2.5), np.full(n, height)])
    return T


def test_box_room_heights():
    """The floor at the carried radar's hand height below the path, the ceiling at the walls' top."""
    floor, ceiling, info = estimate_heights(box_walls(), poses()[:, :3, 3])
    assert abs(floor - FLOOR) < 0.03 and abs(ceiling - CEILING) < 0.05, (floor, ceiling)
    assert info["floor_cue"] == "path height"
    # a room raised by 0.4 m: both follow (the path is carried 0.4 m higher too)
    floor, ceiling, _ = estimate_heights(box_walls(floor=0.4, ceiling=3.2), poses(height=1.7)[:, :3, 3])
    assert abs(floor - 0.4) < 0.03 and abs(ceiling - 3.2) < 0.05, (floor, ceiling)
    # a known floor is used as given
    assert estimate_heights(box_walls(), poses()[:, :3, 3], floor_height=0.1)[0] == 0.1


def test_box_room_floor_points_lie_on_the_floor_inside_the_walls():
    walls = box_walls()
    cfg = LayoutConfig(spacing=0.05)
    pts = plane_points(FLOOR, walls, poses(), FLOOR, CEILING, cfg)
    assert len(pts) > 1000
    assert np.allclose(pts[:, 2], FLOOR)
    x0, x1, y0, y1 = BOX
    assert pts[:, 0].min() >= x0 - 0.1 and pts[:, 0].max() <= x1 + 0.1
    assert pts[:, 1].min() >= y0 - 0.1 and pts[:, 1].max() <= y1 + 0.1
    # below -30 deg elevation the radar sees no floor: on the path's line, none nearer than 1.3 / tan(30 deg)
    # ahead of the first pose (x = 1)
    on_line = np.abs(pts[:, 1] - 2.5) < 0.3
    assert on_line.any() and pts[on_line, 0].min() >= 1.0 + 1.3 / np.tan(np.radians(30)) - 0.05
    # the walls stop it: a box half as long hides the far half of the floor
    short = walls[walls[:, 0] <= 4.0 + 1e-6]
    short = np.concatenate([short, box_walls()[np.isclose(box_walls()[:, 0], 0.0)] + [4.0, 0, 0]])
    pts_short = plane_points(FLOOR, short, poses(), FLOOR, CEILING, cfg)
    assert len(pts_short) > 0 and pts_short[:, 0].max() <= 4.1


def test_no_floor_in_view_gives_no_floor_points():
    """A radar pitched up by 60 deg sees the ceiling, never the floor."""
    _, info = add_layout(box_walls(), np.zeros((0, 3)), poses(pitch_deg=60.0), cfg=LayoutConfig(ceiling=True))
    assert info["floor_points"] == 0 and info["ceiling_points"] > 0
    _, info = add_layout(box_walls(), np.zeros((0, 3)), poses(), cfg=LayoutConfig(ceiling=True))
    assert info["floor_points"] > 0 and info["ceiling_points"] > 0


def test_add_layout_appends_floor_and_ceiling_and_takes_a_known_floor():
    walls = box_walls()
    xyz, info = add_layout(walls, np.zeros((0, 3)), poses(), floor_height=0.2)   # the default: floor only
    assert xyz.shape == (len(walls) + info["floor_points"] + info["ceiling_points"], 3)
    assert np.array_equal(xyz[:len(walls)], walls.astype(np.float32))
    added = xyz[len(walls):]
    assert info["floor_z"] == 0.2 and info["floor_cue"] == "given" and info["floor_points"] > 0
    assert info["ceiling_points"] == 0 and np.allclose(added[:, 2], 0.2)


def test_degenerate_input():
    xyz, info = add_layout(np.zeros((0, 3)), np.zeros((0, 3)), poses())
    assert len(xyz) == 0 and info["skipped"] == "no drawn points"
    xyz, info = add_layout(box_walls(), np.zeros((0, 3)), np.zeros((0, 4, 4)))
    assert len(xyz) == len(box_walls()) and info["skipped"] == "no poses"
    # points on one line: no area to lay a floor in
    line = np.column_stack([np.linspace(0, 5, 50), np.zeros(50), np.linspace(0.5, 2.0, 50)])
    assert len(plane_points(FLOOR, line, poses(), FLOOR, CEILING)) == 0
    with pytest.raises(ValueError, match="non-finite"):
        add_layout(np.full((5, 3), np.nan), np.zeros((0, 3)), poses())
    with pytest.raises(ValueError, match="no radar positions"):
        estimate_heights(box_walls(), np.zeros((0, 3)))
