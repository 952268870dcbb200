"""Minimal scene folders from trimesh meshes, for tests and experiments (real rooms come from scenes/)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from scenes.ply import write_ply
from scenes.room import FORMAT_VERSION


def write_room_folder(room_dir, groups: dict, name: str = "test-room", ground_truth=None) -> Path:
    """Write a scene folder (docs/CONTRACTS.md) that :func:`scenes.load` reads, from trimesh meshes.

    groups: {GROUP: (trimesh.Trimesh, {"itu": ..., "thickness_m": ..., "scattering_coefficient": ...})}.
    ground_truth: optional float [M, 3] points for ground_truth.ply (zero normals); none: an empty cloud.
    The floor polygon is the meshes' bounding rectangle, the height their vertical extent; no parts or
    objects are listed, so walkable space is the rectangle away from its edges.
    """
    room_dir = Path(room_dir)
    (room_dir / "meshes").mkdir(parents=True, exist_ok=True)
    meshes, materials = [], {}
    for group, (mesh, mat) in groups.items():
        f = f"meshes/{group}.ply"
        write_ply(room_dir / f, mesh.vertices, mesh.faces)
        meshes.append({"file": f, "material": group})
        materials[group] = dict(mat)
    lo = np.min([m.bounds[0] for m, _ in groups.values()], axis=0)
    hi = np.max([m.bounds[1] for m, _ in groups.values()], axis=0)
    spec = {"format_version": FORMAT_VERSION, "name": name, "seed": 0, "style": "test",
            "dimensions": {"length_m": float(hi[0] - lo[0]), "width_m": float(hi[1] - lo[1]),
                           "height_m": float(hi[2] - lo[2])},
            "materials": materials, "meshes": meshes, "objects": [],
            "floor_polygon": [[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]]}
    (room_dir / "room.json").write_text(json.dumps(spec, indent=1))
    pts = np.zeros((0, 3), np.float32) if ground_truth is None else np.asarray(ground_truth, np.float32)
    write_ply(room_dir / "ground_truth.ply", pts, normals=np.zeros_like(pts))
    return room_dir
