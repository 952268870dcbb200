"""Minimal scene folders from trimesh meshes, for tests and experiments (real rooms come from scenes/)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import trimesh

from millipcd.ply import write_ply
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
        write_ply(room_dir / f, mesh.vertices, faces=mesh.faces)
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
    zero = np.zeros(len(pts), np.float32)
    write_ply(room_dir / "ground_truth.ply", pts, nx=zero, ny=zero, nz=zero)
    return room_dir


METAL = {"itu": "metal", "thickness_m": 0.01, "scattering_coefficient": 0.0}
PLASTER = {"itu": "plasterboard", "thickness_m": 0.0125, "scattering_coefficient": 0.3}


def plate_mesh(distance, yaw_deg=0.0, width=2.0, height=1.0, z=0.0):
    """A 2 cm thick plate whose front face is ``distance`` m along +x, turned by ``yaw_deg`` about z at
    its face centre (so the specular point moves off-centre as the plate turns)."""
    plate = trimesh.creation.box(extents=(0.02, width, height))
    plate.apply_translation((distance + 0.01, 0, z))
    rot = trimesh.transformations.rotation_matrix(np.radians(yaw_deg), [0, 0, 1], point=(distance, 0, z))
    plate.apply_transform(rot)
    return plate


def box_room_groups(size=(5.0, 4.0, 2.7), cabinet=True):
    """Walls/floor/ceiling of a closed box (inward faces) centred at the origin on the floor, plus an
    optional metal cabinet in one corner."""
    shell = trimesh.creation.box(extents=size)
    shell.apply_translation((0, 0, size[2] / 2))
    shell.invert()
    groups = {"walls": (shell, PLASTER)}
    if cabinet:
        cab = trimesh.creation.box(extents=(0.5, 1.0, 1.8))
        cab.apply_translation((size[0] / 2 - 0.5, size[1] / 2 - 0.8, 0.9))
        groups["cabinet"] = (cab, {**METAL, "scattering_coefficient": 0.1})
    return groups
