"""Named built-in rooms, shipped with the package for the demo and the tests.

Polygon edges are numbered from vertex 0, counter-clockwise; ``Opening.s0/s1`` are measured along the
edge from its start vertex. For the rectangular rooms here: edge 0 is the south wall (y = 0), 1 east
(x = length), 2 north (y = width), 3 west (x = 0).
"""

from __future__ import annotations

import numpy as np

from scenes import furniture as F
from scenes.geometry import Opening, build_shell
from scenes.room import Room

PI = np.pi
# yaw that turns an object's front (+y in its frame) to face +x, -x, +y, -y in the world
FACE_PX, FACE_NX, FACE_PY, FACE_NY = -PI / 2, PI / 2, 0.0, PI


def _rect(length, width):
    return np.array([[0, 0], [length, 0], [length, width], [0, width]], float)


def small_office() -> Room:
    """5.0 x 4.0 x 3.0 m office: concrete outer wall with a 1.6 x 1.4 m window (south), plasterboard
    partitions, a wooden door (west), floorboards, a suspended ceiling; a desk with a monitor and an
    office chair (east), a steel cabinet and a bookshelf (north), a whiteboard (west), a small table with
    a chair, a radiator under the window and a waste bin."""
    L, W, H = 5.0, 4.0, 3.0
    poly = _rect(L, W)
    openings = [Opening(0, 1.7, 3.3, 0.9, 2.3, "window"), Opening(3, 0.4, 1.3, 0.0, 2.1, "door")]
    structure, air = build_shell(poly, H, ["concrete_wall", "plasterboard_wall", "plasterboard_wall", "plasterboard_wall"],
                                 [0.25, 0.10, 0.10, 0.10], "floorboard", "ceiling_board", openings,
                                 floor_thickness=0.2, ceiling_thickness=0.05)
    objects = [
        F.desk("desk", L - 0.41, 1.7, FACE_NX),
        F.monitor("monitor", L - 0.2, 1.7, FACE_NX),
        F.office_chair("chair", L - 1.15, 1.7, FACE_PX),
        F.metal_cabinet("cabinet", 3.9, W - 0.26, FACE_NY),
        F.bookshelf("bookshelf", 2.7, W - 0.185, FACE_NY),
        F.whiteboard("whiteboard", 0.02, 1.3, FACE_PX),
        F.table("table", 1.3, 1.0, FACE_PY, w=1.2, d=0.7),
        F.office_chair("table_chair", 1.3, 1.75, FACE_NY),
        F.radiator("radiator", 2.5, 0.10, FACE_PY),
        F.waste_bin("bin", 4.7, 0.35),
    ]
    return Room("small_office", poly, H, structure, objects, air, seed=None, style="A")


def corridor() -> Room:
    """10.0 x 2.0 x 2.8 m corridor: plasterboard walls with four wooden doors, a concrete end wall with a
    window (east), an open doorway (west), concrete floor, suspended ceiling, two radiators, a steel cabinet
    and a waste bin."""
    L, W, H = 10.0, 2.0, 2.8
    poly = _rect(L, W)
    openings = [Opening(0, 3.0, 3.9, 0.0, 2.1, "door"), Opening(0, 7.0, 7.9, 0.0, 2.1, "door"),
                Opening(2, 2.0, 2.9, 0.0, 2.1, "door"), Opening(2, 6.0, 6.9, 0.0, 2.1, "door"),
                Opening(1, 0.5, 1.5, 0.9, 2.2, "window"), Opening(3, 0.5, 1.5, 0.0, 2.2, "gap")]
    structure, air = build_shell(poly, H, ["plasterboard_wall", "concrete_wall", "plasterboard_wall", "plasterboard_wall"],
                                 [0.10, 0.25, 0.10, 0.10], "concrete_floor", "ceiling_board", openings,
                                 floor_thickness=0.2, ceiling_thickness=0.05)
    objects = [
        F.radiator("radiator_1", 1.5, 0.10, FACE_PY),
        F.radiator("radiator_2", 5.5, 0.10, FACE_PY),
        F.metal_cabinet("cabinet", 9.0, W - 0.21, FACE_NY, w=0.8, d=0.4),
        F.waste_bin("bin", 4.6, W - 0.2),
    ]
    return Room("corridor", poly, H, structure, objects, air, seed=None, style="A")


def cabinet_behind_drywall() -> Room:
    """4.0 x 3.5 x 2.8 m room with concrete walls except the east one, a 0.1 m plasterboard stud wall;
    behind it, outside the room, a 1.0 x 0.5 x 1.9 m steel cabinet faces the wall 5 cm from its outer face
    (the strong-reflector-behind-weak-reflector case of the paper's Section 3.2). A desk and a chair stand
    at the west wall so that the east wall is clear for scanning."""
    L, W, H = 4.0, 3.5, 2.8
    poly = _rect(L, W)
    openings = [Opening(3, 0.4, 1.3, 0.0, 2.1, "door")]
    structure, air = build_shell(poly, H, ["concrete_wall", "plasterboard_wall", "concrete_wall", "concrete_wall"],
                                 [0.20, 0.10, 0.20, 0.20], "concrete_floor", "concrete_ceiling", openings,
                                 floor_thickness=0.2, ceiling_thickness=0.2)
    hidden = F.metal_cabinet("hidden_cabinet", L + 0.10 + 0.05 + 0.25, W / 2, FACE_NX)
    hidden.outside = True
    objects = [
        F.desk("desk", 0.41, 1.2, FACE_PX, w=1.4, d=0.8),
        F.office_chair("chair", 1.15, 1.2, FACE_NX),
        hidden,
    ]
    return Room("cabinet_behind_drywall", poly, H, structure, objects, air, seed=None, style="A")


def l_shaped_lab() -> Room:
    """L-shaped 7.0 x 6.0 x 3.6 m lab (style B materials): a 7 x 3 m wing and a 4 x 3 m wing, concrete walls,
    floor and ceiling, two windows (south), a door (west), a concrete pillar, wooden tables and bookshelves,
    steel lockers, a sofa and a radiator."""
    poly = np.array([[0, 0], [7, 0], [7, 3], [4, 3], [4, 6], [0, 6]], float)
    H = 3.6
    # edges: 0 south (y=0), 1 east (x=7), 2 inner north (y=3, x 7->4), 3 inner east (x=4, y 3->6), 4 north (y=6), 5 west
    openings = [Opening(0, 1.0, 2.4, 0.9, 2.4, "window"), Opening(0, 4.4, 5.8, 0.9, 2.4, "window"),
                Opening(5, 0.3, 1.2, 0.0, 2.1, "door")]
    structure, air = build_shell(poly, H, ["concrete_wall"] * 6, [0.2] * 6, "concrete_floor", "concrete_ceiling", openings,
                                 floor_thickness=0.2, ceiling_thickness=0.2)
    objects = [
        F.radiator("radiator", 1.7, 0.10, FACE_PY),
        F.table("table_1", 2.0, 1.6, FACE_PY),
        F.table("table_2", 5.2, 1.6, FACE_PY),
        F.pillar("pillar", 3.6, 2.6, H),
        F.bookshelf("bookshelf_1", 0.19, 3.1, FACE_PX, material="wood"),
        F.bookshelf("bookshelf_2", 0.19, 4.1, FACE_PX, material="wood"),
        F.metal_cabinet("locker_1", 6.74, 1.5, FACE_NX, w=0.9, d=0.5, h=1.8),
        F.sofa("sofa", 2.0, 6 - 0.46, FACE_NY),
    ]
    return Room("l_shaped_lab", poly, H, structure, objects, air, seed=None, style="B")


from scenes.grid_office import grid_scan_office  # noqa: E402  (the office of the real grid-scan recording)

BUILTINS = {"small_office": small_office, "corridor": corridor, "cabinet_behind_drywall": cabinet_behind_drywall,
            "l_shaped_lab": l_shaped_lab, "grid_scan_office": grid_scan_office}


def builtin(name: str) -> Room:
    """A built-in room by name (see ``BUILTINS``)."""
    if name not in BUILTINS:
        raise ValueError(f"unknown built-in room {name!r}; available: {', '.join(BUILTINS)}")
    return BUILTINS[name]()
