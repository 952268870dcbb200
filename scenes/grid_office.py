"""``grid_scan_office``: the office of the real grid-scan recording (``iwr6843isk_sar_grid_zhuoming34``).

Built from that recording's ZED Mini depth image (f = 700 px, read as points by ``hardware.depthcam``) and
its left camera picture, with the camera taken as level and at the radar (the array centre). Room frame:
x along the radar's boresight, y to its left, z up from the floor; the radar's array centre sits at
``RADAR_IN_ROOM`` (0, 0, 0.65 m) looking along +x. What the depth image gives (camera frame, metres):
the office chair's back 1.6 m ahead (seat front 1.5 m), a desk on the right (top 0.12 m above the camera,
2.0-2.4 m, y -0.5..-1.7), a second office chair beyond it, a desk with a wall cabinet on the left
(y 0.5..1.1), grey drawer cabinets at the far left 0.9 m ahead, a white block wall 2.65 m ahead on the
left, and right of it a recess whose wall is 3.1-3.3 m away with a large TV on it (no valid depth: its
screen reflects). Heights are rough (the white floor gives poor depth): the camera at 0.65 m puts the desk
tops at 0.77 m.

What the picture adds, built with ``scenes.furniture`` parts: the chair has an upholstered back and
seat, armrests and a black plastic five-star base on castors (no flat metal); the right desk is a black
sit-stand frame (two steel columns on feet) carrying the monitor, a keyboard and a plastic storage box;
the chair beyond it has a mesh back on a chrome base; the left desk carries cardboard boxes and plastic
containers, with a large cardboard box under it; the drawer unit has separate drawer fronts; two blue
network cables lie in loops on the floor in front of the chair. Positions are those of the depth image;
sizes of the small objects are estimated from the picture.
"""

from __future__ import annotations

import numpy as np

from scenes import clutter as C
from scenes import furniture as F
from scenes.clutter import lift as on
from scenes.geometry import build_shell
from scenes.room import Room

# the small objects the camera picture shows (the density calibration of scenes.clutter: ``clutter_fit``):
# on the desk tops a keyboard, two containers and two boxes on the left desk with a container on one, on the
# floor the box under the left desk, and two cables
CLUTTER_SEEN = {"top": 6, "floor": 1, "cable": 2}
RADAR_IN_ROOM = (0.0, 0.0, 0.65)   # [m] the array centre; the radar looks along +x, level
PI = np.pi
FACE_NX, FACE_NY = PI / 2, PI      # yaw turning an object's front (+y in its frame) to -x, -y


def room_T_radar() -> np.ndarray:
    """float64 [4, 4]: the array-centre radar frame in the room frame (a translation)."""
    T = np.eye(4)
    T[:3, 3] = RADAR_IN_ROOM
    return T


def clutter_fit() -> tuple[float, float]:
    """(density, standard error) of ``scenes.clutter`` that explains ``CLUTTER_SEEN`` on this office's
    furniture (its desks, tables and walls): ``scenes.clutter.fit_density``. The unseen part of the office
    (behind the radar) is modelled without clutter, so the fit leans low."""
    room = grid_scan_office()
    furniture = [o for o in room.objects if o.kind not in C.CLUTTER_KINDS]
    return C.fit_density(CLUTTER_SEEN, C.expected_counts(furniture, room.floor_polygon))


def grid_scan_office() -> Room:
    """The office in front of the radar of the grid-scan recording (see the module docstring)."""
    H = 2.8
    # counter-clockwise: right wall (y = -2.6), the recess wall (x = 3.2), the recess side (y = 0.2),
    # the block wall on the left (x = 2.75), the left wall (y = 1.5), the wall behind the radar (x = -0.6)
    poly = np.array([[-0.6, -2.6], [3.2, -2.6], [3.2, 0.2], [2.75, 0.2], [2.75, 1.5], [-0.6, 1.5]], float)
    structure, air = build_shell(poly, H, ["plasterboard_wall", "concrete_wall", "concrete_wall", "concrete_wall",
                                           "plasterboard_wall", "plasterboard_wall"], [0.1, 0.2, 0.2, 0.2, 0.1, 0.1],
                                 "concrete_floor", "ceiling_board", [], floor_thickness=0.2, ceiling_thickness=0.05)
    rng = np.random.default_rng(34)    # the open boxes' and containers' details
    right, left = -1.05, 0.85          # y of the two desks' centres
    top_r, top_l = 0.77, 0.85          # their top heights
    objects = [
        F.office_chair("chair", 1.55, 0.02, FACE_NX),
        F.desk("desk_right", 2.38, right, FACE_NX, w=1.3, d=0.75, h=0.77, frame="T"),
        F.monitor("monitor", 2.6, right + 0.05, FACE_NX, z0=0.77, w=0.55, h=0.33),
        on(C.keyboard("keyboard", 2.3, right + 0.05, FACE_NX, rng), top_r),
        on(C.container("container_right", 2.5, right - 0.5, FACE_NX, rng, size=(0.45, 0.3, 0.14)), top_r),
        F.office_chair("chair_right", 2.25, -2.05, FACE_NX, back="mesh", base="steel"),
        F.desk("desk_left", 2.05, left, FACE_NY, w=1.2, d=0.6, h=0.85, frame="panel"),
        on(C.box("box_left_1", 1.75, left + 0.05, FACE_NY + 0.1, rng, size=(0.3, 0.25, 0.25), open_top=False), top_l),
        on(C.box("box_left_2", 2.1, left + 0.1, FACE_NY, rng, size=(0.28, 0.3, 0.2), open_top=True), top_l),
        on(C.container("container_left_1", 2.45, left + 0.05, FACE_NY, rng, size=(0.3, 0.25, 0.12)), top_l),
        on(C.container("container_left_2", 1.75, left + 0.05, FACE_NY + 0.1, rng, size=(0.28, 0.22, 0.11)),
           top_l + 0.25),   # on the first box
        C.box("box_under", 2.1, left + 0.02, FACE_NY, rng, size=(0.5, 0.35, 0.45), open_top=False),
        F.metal_cabinet("wall_cabinet", 2.05, 1.3, FACE_NY, w=1.2, d=0.35, h=0.5, z0=1.35),
        F.drawer_unit("drawers", 1.17, 1.05, FACE_NX, w=0.8, d=0.5, h=1.3, drawers=3),
        F.tv("tv", 3.165, -0.8, FACE_NX, w=1.9, h=1.07, z0=1.29),
        C.cable("cable_1", None, None, path=[(1.45, 0.55), (1.25, 0.45), (1.05, 0.2), (1.0, -0.1), (1.15, -0.35),
                                             (1.5, -0.5), (1.9, -0.45)]),
        C.cable("cable_2", None, None, path=[(2.05, -0.8), (2.35, -0.85), (2.65, -1.0), (2.7, -1.3)]),
    ]
    return Room("grid_scan_office", poly, H, structure, objects, air, seed=None, style="A")
