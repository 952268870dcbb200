"""scenes: parametric indoor rooms with 60 GHz materials and dense ground truth (numpy + trimesh only).

    import scenes
    room = scenes.builtin("small_office")          # or scenes.generate(seed, style="A"|"B", clutter=1.0)
    room.save("out/office")                        # scene folder (docs/CONTRACTS.md)
    room = scenes.load("out/office")
    room.meshes, room.materials, room.ground_truth, room.walkable(xy, clearance), room.bounds
    mask = scenes.visible_points(room, poses, fov=(60, 30), max_range=10.0)   # bool [M]
"""

from scenes.builtin import BUILTINS, builtin
from scenes.generate import STYLES, generate
from scenes.geometry import Obj, Opening, Part
from scenes.io import load, save_room
from scenes.materials import ITU_60GHZ, MATERIALS, Material
from scenes.room import GT_SPACING, Room
from scenes.visibility import visible_points

__all__ = ["BUILTINS", "builtin", "STYLES", "generate", "Obj", "Opening", "Part", "load", "save_room", "ITU_60GHZ",
           "MATERIALS", "Material", "GT_SPACING", "Room", "visible_points"]
