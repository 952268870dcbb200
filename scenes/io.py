"""Scene folders (docs/CONTRACTS.md): write and read ``room.json``, ``meshes/GROUP.ply``,
``ground_truth.ply`` and ``preview.png``. PLYs are :mod:`millipcd.ply`'s: plain binary little-endian, written
byte-for-byte deterministically (no timestamps or comments), which Mitsuba's ``ply`` shape and trimesh read.

Loading a folder in Sionna RT 2.2 (checked with the built-in rooms): one ``<shape type="ply">`` per mesh
with ``face_normals`` true (boxes share corner vertices), and one ``itu-radio-material`` bsdf per group
whose id differs from the shape's (Sionna strips "mesh-"/"mat-" prefixes and object and material names
share one namespace, so use e.g. ``mesh-GROUP`` and ``mat-rm_GROUP``). ``floorboard`` is only defined
from 50 GHz and ``load_scene`` evaluates materials at its default 3.5 GHz: load it as another type, set
``scene.frequency``, then assign an ``ITURadioMaterial(..., "floorboard", ...)`` to that object."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import trimesh

from millipcd.ply import read_ply
from scenes.geometry import Obj, Part, check_rectilinear
from scenes.materials import Material
from scenes.room import FORMAT_VERSION, Room


def read_point_ply(path) -> tuple[np.ndarray, np.ndarray]:
    """(points float32 [M, 3], normals float32 [M, 3]) of a ``ground_truth.ply`` (vertices with nx, ny, nz)."""
    xyz, attrs = read_ply(path)
    if not {"nx", "ny", "nz"} <= set(attrs):
        raise ValueError(f"{path}: expected vertex normals nx, ny, nz, got {sorted(attrs)}")
    return xyz, np.stack([attrs["nx"], attrs["ny"], attrs["nz"]], axis=1).astype(np.float32)


REQUIRED_KEYS = ("format_version", "name", "materials", "meshes", "objects", "floor_polygon", "dimensions")


def save_room(room: Room, out_dir, preview: bool = True) -> Path:
    """Write the scene folder; returns its path (:meth:`scenes.Room.save`)."""
    return room.save(out_dir, preview=preview)


def _part(d: dict, obj: str = "") -> Part:
    return Part(str(d["material"]), tuple(map(float, d["center"])), tuple(map(float, d["size"])), float(d.get("yaw", 0.0)),
                str(d.get("object", obj)), float(d.get("pitch", 0.0)), float(d.get("roll", 0.0)),
                str(d.get("shape", "box")))


def load(room_dir) -> Room:
    """Read a scene folder. A missing or malformed file raises a one-line FileNotFoundError/ValueError naming it."""
    root = Path(room_dir)
    meta_path = root / "room.json"
    if not meta_path.is_file():
        raise FileNotFoundError(f"{meta_path}: missing (not a scene folder)")
    try:
        meta = json.loads(meta_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{meta_path}: not valid JSON ({e})") from None
    missing = [k for k in REQUIRED_KEYS if k not in meta] if isinstance(meta, dict) else list(REQUIRED_KEYS)
    if missing:
        raise ValueError(f"{meta_path}: missing key(s) {', '.join(missing)}")
    if meta["format_version"] != FORMAT_VERSION:
        raise ValueError(f"{meta_path}: format_version {meta['format_version']!r}, expected {FORMAT_VERSION}")
    try:
        materials = {g: Material.from_json(m) for g, m in meta["materials"].items()}
        objects = [Obj(o["name"], o["kind"], [_part(p, o["name"]) for p in o["parts"]], bool(o.get("outside", False)))
                   for o in meta["objects"]]
        structure = [_part(p) for p in meta.get("structure", [])]
        air = [_part(p) for p in meta.get("air", [])]
        poly = check_rectilinear(meta["floor_polygon"], f"{meta_path}: floor_polygon")
        height = float(meta["dimensions"]["height_m"])
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{meta_path}: malformed ({type(e).__name__}: {e})") from None
    meshes = {}
    for entry in meta["meshes"]:
        group, path = entry.get("material"), root / str(entry.get("file"))
        if group not in materials:
            raise ValueError(f"{meta_path}: mesh {path.name} names material {group!r}, not in 'materials'")
        if not path.is_file():
            raise FileNotFoundError(f"{path}: missing")
        try:
            m = trimesh.load(path, file_type="ply", process=False, force="mesh")
        except Exception as e:  # trimesh raises many types on bad files
            raise ValueError(f"{path}: unreadable PLY ({type(e).__name__}: {e})") from None
        if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
            raise ValueError(f"{path}: no triangles")
        meshes[group] = m
    room = Room(str(meta["name"]), poly, height, structure, objects, air, meta.get("seed"), meta.get("style"),
                float(meta.get("gt_spacing_m", 0.02)))
    room._materials, room._meshes = materials, meshes
    room._mesh_files = {entry.get("material"): root / str(entry.get("file")) for entry in meta["meshes"]}
    room._ground_truth = read_point_ply(root / "ground_truth.ply")
    return room
