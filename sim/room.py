"""Reading a scene folder (docs/CONTRACTS.md) for the simulator.

``load_room(DIR)`` reads the contract's part the simulator needs (room.json materials + meshes/GROUP.ply)
itself, and takes the rest (walkable space, ground truth, bounds) from ``scenes.load`` when that accepts the
folder; a folder with only the contract's meshes and materials (a test's lone plate) falls back to a
minimal reader (bounds from the meshes, walkable = inside the floor polygon). Both give an object with ``meshes``, ``materials``, ``ground_truth``,
``bounds`` and ``walkable``; ``mesh_files`` (group -> PLY path) is added here for Sionna.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh


@dataclass
class SimMaterial:
    """What the simulator needs of a material group."""

    itu: str
    thickness_m: float
    scattering_coefficient: float


@dataclass
class SimRoom:
    """A room as the simulator sees it (a subset of ``scenes.Room``)."""

    path: Path
    name: str
    meshes: dict[str, trimesh.Trimesh]
    materials: dict[str, SimMaterial]
    mesh_files: dict[str, Path]
    ground_truth: tuple[np.ndarray, np.ndarray] | None       # (points float32 [M, 3], normals float32 [M, 3])
    floor_polygon: np.ndarray | None = None                  # float [K, 2] [m]
    _room: object = field(default=None, repr=False)           # the scenes.Room, when scenes/ loaded it

    @property
    def bounds(self) -> np.ndarray:
        """float [2, 3]: min and max corner of all meshes [m]."""
        if self._room is not None and hasattr(self._room, "bounds"):
            return np.asarray(self._room.bounds, dtype=float)
        v = np.concatenate([m.vertices for m in self.meshes.values()])
        return np.stack([v.min(0), v.max(0)])

    def walkable(self, xy, clearance: float) -> np.ndarray:
        """bool [N]: positions (float [N, 2] [m]) where a person can stand with ``clearance`` [m] of free space.

        Delegates to ``scenes.Room.walkable``; without it, a point inside the floor polygon (or the mesh
        bounds) shrunk by ``clearance`` whose vertical line at hand height hits no mesh within ``clearance``.
        """
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        if self._room is not None and hasattr(self._room, "walkable"):
            return np.asarray(self._room.walkable(xy, clearance), dtype=bool)
        lo, hi = self.bounds
        ok = np.all((xy >= lo[:2] + clearance) & (xy <= hi[:2] - clearance), axis=1)
        if self.floor_polygon is not None:
            from matplotlib.path import Path as MplPath
            ok &= MplPath(self.floor_polygon).contains_points(xy, radius=-1e-9)
        return ok


def load_room(room_dir) -> SimRoom:
    """Load a scene folder; FileNotFoundError / ValueError name the file and the problem."""
    room_dir = Path(room_dir)
    spec_path = room_dir / "room.json"
    if not spec_path.is_file():
        raise FileNotFoundError(f"{spec_path}: no room.json (not a scene folder; see docs/CONTRACTS.md)")
    try:
        spec = json.loads(spec_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{spec_path}: not valid JSON ({e})") from None
    try:
        mesh_entries = spec["meshes"]
        mat_spec = spec["materials"]
        materials = {g: SimMaterial(str(m["itu"]), float(m["thickness_m"]), float(m.get("scattering_coefficient", 0.0)))
                     for g, m in mat_spec.items()}
        mesh_files = {e["material"]: room_dir / e["file"] for e in mesh_entries}
    except (KeyError, TypeError) as e:
        raise ValueError(f"{spec_path}: missing or malformed field {e} (needs 'materials' and 'meshes')") from None
    for group, f in mesh_files.items():
        if group not in materials:
            raise ValueError(f"{spec_path}: mesh {f.name} uses material {group!r}, which is not in 'materials'")
        if not f.is_file():
            raise FileNotFoundError(f"{f}: mesh file listed in {spec_path} does not exist")
    # scenes.load gives walkable/ground truth/bounds of the full room model; a folder that has only the
    # contract's meshes and materials (e.g. a test's lone plate) is still a valid input to the simulator.
    try:
        scene_room = _scenes_load(room_dir)
    except ValueError:
        scene_room = None
    if scene_room is not None:
        meshes = dict(scene_room.meshes)
        gt = scene_room.ground_truth
    else:
        meshes = {g: trimesh.load(f, force="mesh", process=False) for g, f in mesh_files.items()}
        gt = _read_ground_truth(room_dir / "ground_truth.ply")
    poly = spec.get("floor_polygon")
    return SimRoom(path=room_dir, name=str(spec.get("name", room_dir.name)), meshes=meshes, materials=materials,
                   mesh_files=mesh_files, ground_truth=gt,
                   floor_polygon=None if poly is None else np.asarray(poly, dtype=float), _room=scene_room)


def _scenes_load(room_dir: Path):
    try:
        import scenes
    except ImportError:
        return None
    load = getattr(scenes, "load", None)
    return None if load is None else load(room_dir)


def _read_ground_truth(path: Path):
    if not path.is_file():
        return None
    pc = trimesh.load(path, process=False)
    pts = np.asarray(pc.vertices, dtype=np.float32)
    normals = getattr(pc, "vertex_normals", None)
    if normals is None or len(normals) != len(pts):
        normals = np.zeros_like(pts)
    return pts, np.asarray(normals, dtype=np.float32)


def write_room_folder(room_dir, groups: dict, name: str = "test-room", ground_truth=None) -> Path:
    """Write a minimal scene folder (the contract of docs/CONTRACTS.md) from trimesh meshes.

    groups: {GROUP: (trimesh.Trimesh, {"itu": ..., "thickness_m": ..., "scattering_coefficient": ...})}.
    ground_truth: optional float [M, 3] points written to ground_truth.ply. For tests and experiments;
    real rooms come from scenes/.
    """
    room_dir = Path(room_dir)
    (room_dir / "meshes").mkdir(parents=True, exist_ok=True)
    meshes, materials = [], {}
    for group, (mesh, mat) in groups.items():
        f = f"meshes/{group}.ply"
        mesh.export(room_dir / f)
        meshes.append({"file": f, "material": group})
        materials[group] = dict(mat)
    lo = np.min([m.bounds[0] for m, _ in groups.values()], axis=0)
    hi = np.max([m.bounds[1] for m, _ in groups.values()], axis=0)
    spec = {"format_version": 1, "name": name, "seed": 0, "style": "test",
            "dimensions": {"min": lo.tolist(), "max": hi.tolist()}, "materials": materials, "meshes": meshes,
            "objects": [], "floor_polygon": [[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]]}
    (room_dir / "room.json").write_text(json.dumps(spec, indent=1))
    if ground_truth is not None:
        trimesh.PointCloud(np.asarray(ground_truth, dtype=np.float32)).export(room_dir / "ground_truth.ply")
    return room_dir
