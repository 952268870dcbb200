"""``grid_scan_office``: the office of the real grid-scan recording (``iwr6843isk_sar_grid_zhuoming34``) in boxes.

Built from that recording's ZED Mini depth image (f = 700 px, read as points by ``hardware.depthcam``) and
its left camera picture, with the camera taken as level and at the radar (the array centre). Room frame:
x along the radar's boresight, y to its left, z up from the floor; the radar's array centre sits at
``RADAR_IN_ROOM`` (0, 0, 0.65 m) looking along +x. What the depth image gives (camera frame, metres):
the office chair's back 1.6 m ahead (seat front 1.5 m), a desk on the right (top 0.12 m above the camera,
2.0-2.4 m, y -0.5..-1.7), a second office chair beyond it, a desk with a wall cabinet on the left
(y 0.5..1.1), grey drawer cabinets at the far left 0.9 m ahead, a white block wall 2.65 m ahead on the
left, and right of it a recess whose wall is 3.1-3.3 m away with a large TV on it (no valid depth: its
screen reflects). Heights are rough (the white floor gives poor depth): the camera at 0.65 m puts the desk
tops at 0.77 m. Everything is a rough box; the point is the same layout at the same ranges, not detail.
"""

from __future__ import annotations

import numpy as np

from scenes import furniture as F
from scenes.geometry import Obj, Part, build_shell
from scenes.room import Room

RADAR_IN_ROOM = (0.0, 0.0, 0.65)   # [m] the array centre; the radar looks along +x, level
PI = np.pi
FACE_NX, FACE_NY = PI / 2, PI      # yaw turning an object's front (+y in its frame) to -x, -y


def room_T_radar() -> np.ndarray:
    """float64 [4, 4]: the array-centre radar frame in the room frame (a translation)."""
    T = np.eye(4)
    T[:3, 3] = RADAR_IN_ROOM
    return T


def grid_scan_office() -> Room:
    """The office in front of the radar of the grid-scan recording (see the module docstring)."""
    H = 2.8
    # counter-clockwise: right wall (y = -2.6), the recess wall (x = 3.2), the recess side (y = 0.2),
    # the block wall on the left (x = 2.75), the left wall (y = 1.5), the wall behind the radar (x = -0.6)
    poly = np.array([[-0.6, -2.6], [3.2, -2.6], [3.2, 0.2], [2.75, 0.2], [2.75, 1.5], [-0.6, 1.5]], float)
    structure, air = build_shell(poly, H, ["plasterboard_wall", "concrete_wall", "concrete_wall", "concrete_wall",
                                           "plasterboard_wall", "plasterboard_wall"], [0.1, 0.2, 0.2, 0.2, 0.1, 0.1],
                                 "concrete_floor", "ceiling_board", [], floor_thickness=0.2, ceiling_thickness=0.05)
    tv = Obj("tv", "tv", [Part("metal", (3.16, -0.8, 1.82), (0.06, 1.9, 1.07), 0.0, "tv")])
    objects = [
        F.office_chair("chair", 1.55, 0.02, FACE_NX),
        F.desk("desk_right", 2.38, -1.05, FACE_NX, w=1.3, d=0.75, h=0.77),
        F.monitor("monitor", 2.6, -1.05, FACE_NX, z0=0.77),
        F.office_chair("chair_right", 2.25, -2.05, FACE_NX),
        F.desk("desk_left", 2.05, 0.85, FACE_NY, w=1.2, d=0.6, h=0.85),
        F.metal_cabinet("wall_cabinet", 2.05, 1.3, FACE_NY, w=1.2, d=0.35, h=0.5),
        F.metal_cabinet("drawers", 1.17, 1.05, FACE_NX, w=0.8, d=0.5, h=1.3),
        tv,
    ]
    # the wall cabinet hangs above the left desk
    cab = objects[5]
    cab.parts = [Part(p.material, (p.center[0], p.center[1], p.center[2] + 1.35), p.size, p.yaw, p.object)
                 for p in cab.parts]
    return Room("grid_scan_office", poly, H, structure, objects, air, seed=None, style="A")
