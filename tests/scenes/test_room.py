"""Geometry, ground truth and walkability of rooms, against hand-computed answers."""

import numpy as np
import pytest
import trimesh

import scenes
from scenes import furniture as F
from scenes.geometry import Opening, build_shell, rectangles_of
from scenes.room import Room

SPACING = 0.05  # coarse ground truth for the small hand-built rooms (fast)


def empty_room(L=4.0, W=3.0, H=2.5, objects=(), openings=()):
    poly = np.array([[0, 0], [L, 0], [L, W], [0, W]], float)
    structure, air = build_shell(poly, H, ["plasterboard_wall"] * 4, [0.1] * 4, "floorboard", "ceiling_board",
                                 list(openings))
    return Room("test", poly, H, structure, list(objects), air, seed=1, gt_spacing=SPACING)


def test_every_part_is_closed_with_outward_normals(office):
    from scenes.geometry import CYLINDER_SECTIONS

    for group, mesh in office.meshes.items():
        assert mesh.is_watertight and mesh.is_winding_consistent, group
    shapes = set()
    for part in office.parts:
        m = part.mesh()
        shapes.add(part.shape)
        assert len(m.faces) == (12 if part.shape == "box" else 4 * CYLINDER_SECTIONS - 4)
        # positive volume: normals point out; a prism of n sides in an ellipse of semi-axes a, b: n/2 a b sin(2 pi/n) h
        n, (sx, sy, sz) = CYLINDER_SECTIONS, part.size
        expect = sx * sy * sz if part.shape == "box" else n / 2 * sx / 2 * sy / 2 * np.sin(2 * np.pi / n) * sz
        assert m.volume == pytest.approx(expect, rel=1e-9)
        assert np.allclose(m.center_mass, part.center, atol=1e-9)  # both solids are symmetric about their centre
    assert shapes == {"box", "cylinder"}
    assert sum(len(m.faces) for m in office.meshes.values()) < 20000


def test_wall_faces_seen_from_inside_point_into_the_room(office):
    shell = trimesh.util.concatenate([p.mesh() for p in office.structure])
    origin = np.array([2.5, 2.0, 1.5])
    az = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    el = np.deg2rad(np.array([-60, -20, 0, 20, 60]))
    A, E = np.meshgrid(az, el)
    d = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], axis=-1).reshape(-1, 3)
    tri, ray, loc = shell.ray.intersects_id(np.tile(origin, (len(d), 1)), d, multiple_hits=False, return_locations=True)
    assert len(ray) == len(d)  # the room is closed: every ray from inside hits the shell
    cosines = np.einsum("ij,ij->i", shell.face_normals[tri], d[ray])
    assert np.all(cosines < -1e-6)


def test_rectilinear_polygon_decomposes_into_disjoint_rectangles():
    L = np.array([[0, 0], [6, 0], [6, 3], [4, 3], [4, 5], [0, 5]], float)
    rects = rectangles_of(L)
    assert sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in rects) == pytest.approx(6 * 3 + 4 * 2)
    assert sorted(rects) == [(0.0, 0.0, 6.0, 3.0), (0.0, 3.0, 4.0, 5.0)]


def test_ground_truth_of_an_empty_box_covers_the_six_inner_faces_uniformly():
    L, W, H = 4.0, 3.0, 2.5
    room = empty_room(L, W, H)
    P, N = room.ground_truth
    area = 2 * (L * W + L * H + W * H)
    assert len(P) == pytest.approx(area / SPACING ** 2, rel=0.01)
    on_face = (np.isclose(P[:, 0], 0, atol=1e-5) | np.isclose(P[:, 0], L, atol=1e-5) | np.isclose(P[:, 1], 0, atol=1e-5)
               | np.isclose(P[:, 1], W, atol=1e-5) | np.isclose(P[:, 2], 0, atol=1e-5) | np.isclose(P[:, 2], H, atol=1e-5))
    assert on_face.all()
    assert np.allclose(np.linalg.norm(N, axis=1), 1)
    # normals point into the room: a step along the normal moves towards the centre
    centre = np.array([L / 2, W / 2, H / 2], np.float32)
    assert np.all(np.linalg.norm(P + 0.1 * N - centre, axis=1) < np.linalg.norm(P - centre, axis=1))
    floor = np.isclose(P[:, 2], 0, atol=1e-5)
    assert floor.sum() == pytest.approx(L * W / SPACING ** 2, rel=0.02)
    # uniform: each 1 m x 1 m floor tile holds 1/spacing² points (one jittered sample per cell), less the
    # few within the 1 mm contact tolerance of a wall
    tiles = np.histogram2d(P[floor, 0], P[floor, 1], bins=[4, 3], range=[[0, 4], [0, 3]])[0]
    per_tile = round(1 / SPACING ** 2)
    assert np.all((tiles <= per_tile) & (tiles >= 0.99 * per_tile))


def test_ground_truth_excludes_hidden_faces():
    free = F.metal_cabinet("free", 1.0, 1.5, 0.0)  # 1.0 x 0.5 x 1.9 m, free-standing
    flush = F.metal_cabinet("flush", 3.0, 0.25, 0.0)  # back touching the south wall's inner face (y = 0)
    room = empty_room(objects=[free, flush])
    P, _ = room.ground_truth
    Pd = P.astype(float)
    for cab in (free, flush):
        c = cab.parts[0].center
        under = (P[:, 2] < 1e-4) & (np.abs(P[:, 0] - c[0]) < 0.49) & (np.abs(P[:, 1] - c[1]) < 0.24)
        assert not under.any()  # no floor under a cabinet
    on_free = free.parts[0].contains(Pd, 1e-4)
    on_flush = flush.parts[0].contains(Pd, 1e-4)
    top, front, side = 1.0 * 0.5, 1.0 * 1.9, 0.5 * 1.9
    assert on_free.sum() == pytest.approx((top + 2 * front + 2 * side) / SPACING ** 2, rel=0.03)
    assert on_flush.sum() == pytest.approx((top + front + 2 * side) / SPACING ** 2, rel=0.03)  # no back
    behind = (np.abs(P[:, 1]) < 1e-4) & (np.abs(P[:, 0] - 3.0) < 0.49) & (P[:, 2] < 1.89)
    assert not behind.any()  # no wall behind the flush cabinet


def test_object_outside_the_room_is_not_ground_truth(drywall):
    P, _ = drywall.ground_truth
    assert P[:, 0].max() <= 4.0 + 1e-5  # the east wall's inner face is at x = 4; the hidden cabinet is at 4.15-4.65 m
    assert "metal" in drywall.materials and any(o.outside for o in drywall.objects)


def test_window_reveal_and_pane_are_ground_truth():
    room = empty_room(openings=[Opening(0, 1.0, 2.0, 0.9, 2.0, "window")])
    P, N = room.ground_truth
    pane = np.isclose(P[:, 1], -(0.05 - 0.003), atol=1e-5)  # glass inner face, mid-wall (0.1 m thick), outside y = 0
    assert pane.sum() == pytest.approx(1.0 * 1.1 / SPACING ** 2, rel=0.05)
    assert np.all(N[pane] == [0, 1, 0])
    assert P[:, 1].min() >= -0.047 - 1e-5  # nothing beyond the pane


def test_walkable(office):
    xy = np.array([[2.5, 2.0],  # middle of the room
                   [4.6, 1.7],  # inside the desk
                   [0.1, 3.0],  # 10 cm from the west wall
                   [6.0, 2.0],  # outside
                   [3.9, 3.2]])  # 24 cm in front of the cabinet (front at y = 3.49)
    assert office.walkable(xy, 0.2).tolist() == [True, False, False, False, True]
    assert office.walkable(xy, 0.3).tolist() == [True, False, False, False, False]


def test_walkable_excludes_the_notch_of_an_l_shaped_room():
    poly = np.array([[0, 0], [6, 0], [6, 3], [4, 3], [4, 5], [0, 5]], float)
    s, air = build_shell(poly, 3.0, ["concrete_wall"] * 6, [0.2] * 6, "concrete_floor", "concrete_ceiling", [])
    room = Room("L", poly, 3.0, s, [], air)
    assert room.walkable(np.array([[5, 4], [5, 1.5], [2, 4]]), 0.3).tolist() == [False, True, True]


def test_bounds_include_the_walls(office):
    lo, hi = office.bounds
    assert np.allclose(lo, [-0.1, -0.25, -0.2]) and np.allclose(hi, [5.1, 4.1, 3.05])


def test_builtins_have_the_issue_s_furniture(office):
    kinds = {o.kind for o in office.objects}
    assert {"desk", "bookshelf", "metal_cabinet", "office_chair", "whiteboard"} <= kinds
    assert "glass" in office.materials
    d = office.dimensions
    assert (d["length_m"], d["width_m"], d["height_m"]) == (5.0, 4.0, 3.0)
    corridor = scenes.builtin("corridor")
    assert corridor.dimensions["length_m"] / corridor.dimensions["width_m"] >= 4
    with pytest.raises(ValueError, match="available"):
        scenes.builtin("castle")
