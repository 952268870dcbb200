"""``Room``: the solid parts of an indoor scene, its materials, meshes, ground truth and walkable area.

Ground truth: points sampled uniformly (one jittered sample per ``gt_spacing`` x ``gt_spacing`` cell,
default 2 cm, i.e. 2 500 points per m²) on every part face that can be seen from inside the room: the
face's outside, 2 cm along its normal, must be room air (inside the floor polygon between floor and
ceiling, or inside a window/doorway reveal, and in no other part), and the face must not be covered by
another part (a leg under a desk top, the floor under a cabinet, the wall behind a shelf). So the back of
furniture standing 1 cm from a wall is not ground truth: no sensor in the room sees into that gap. Objects outside the walls (the
cabinet behind drywall) are in the meshes but not in the ground truth, which is what an optical sensor
in the room could observe. The issue's 1 cm² per point would give ~10^6 points for a 5 x 4 m office;
2 cm keeps ground_truth.ply at a few MB and is finer than the radar's 3.75 cm range resolution.
"""

from __future__ import annotations

import json
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from scenes.geometry import Obj, Part, distance_to_rect, distance_to_segments, points_in_polygon
from scenes.materials import MATERIALS, Material
from millipcd.ply import write_ply

GT_SPACING = 0.02  # [m] default ground-truth sample spacing (1 point per 4 cm²)
FORMAT_VERSION = 1
WALKABLE_MAX_Z = 1.8  # [m] parts whose bottom is below this block walking (ceiling lamps would not)


@dataclass
class Room:
    """An indoor scene. ``structure``: walls, slabs, windows and doors; ``objects``: furniture (some may be
    ``outside``); ``air``: window/doorway reveal boxes counted as interior for ground truth."""

    name: str
    floor_polygon: np.ndarray  # float64 [K, 2], counter-clockwise [m]
    height: float  # floor-to-ceiling [m]
    structure: list[Part]
    objects: list[Obj]
    air: list[Part] = field(default_factory=list)
    seed: int | None = None
    style: str | None = None
    gt_spacing: float = GT_SPACING
    _meshes: dict | None = field(default=None, repr=False)
    _ground_truth: tuple | None = field(default=None, repr=False)
    _materials: dict | None = field(default=None, repr=False)
    _mesh_files: dict | None = field(default=None, repr=False)
    _obstacles: list | None = field(default=None, repr=False)

    # ---- derived geometry -------------------------------------------------------------------------
    @property
    def parts(self) -> list[Part]:
        return list(self.structure) + [p for o in self.objects for p in o.parts]

    @property
    def materials(self) -> dict[str, Material]:
        """Material group name -> Material, for the groups present (sorted by name)."""
        if self._materials is None:
            groups = sorted({p.material for p in self.parts})
            unknown = [g for g in groups if g not in MATERIALS]
            if unknown:
                raise ValueError(f"room {self.name}: unknown material group(s) {unknown}")
            self._materials = {g: MATERIALS[g] for g in groups}
        return self._materials

    @property
    def meshes(self) -> dict[str, trimesh.Trimesh]:
        """Material group -> one triangle mesh of all its boxes (world frame, metres, outward normals)."""
        if self._meshes is None:
            by_group: dict[str, list] = {g: [] for g in self.materials}
            for p in self.parts:
                by_group[p.material].append(p.mesh())
            self._meshes = {g: _concatenate(ms) for g, ms in by_group.items()}
        return self._meshes

    @property
    def mesh_files(self) -> dict[str, Path] | None:
        """Material group -> its ``meshes/GROUP.ply`` in the scene folder this room was read from
        (:func:`scenes.load`); None for a room built in memory (saved or not: a folder can move)."""
        return self._mesh_files

    def mesh(self) -> trimesh.Trimesh:
        """All groups in one mesh (for ray casting)."""
        return _concatenate([self.meshes[g] for g in sorted(self.meshes)])

    @property
    def bounds(self) -> np.ndarray:
        """float64 [2, 3]: (min, max) corner of all meshes [m]."""
        b = np.array([m.bounds for m in self.meshes.values()])
        return np.stack([b[:, 0].min(axis=0), b[:, 1].max(axis=0)])

    @property
    def ground_truth(self) -> tuple[np.ndarray, np.ndarray]:
        """(points float32 [M, 3], normals float32 [M, 3]): dense samples of the inward-visible surfaces."""
        if self._ground_truth is None:
            self._ground_truth = sample_ground_truth(self)
        return self._ground_truth

    @property
    def dimensions(self) -> dict:
        lo, hi = self.floor_polygon.min(axis=0), self.floor_polygon.max(axis=0)
        x, y = self.floor_polygon[:, 0], self.floor_polygon[:, 1]
        area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
        return {"length_m": float(hi[0] - lo[0]), "width_m": float(hi[1] - lo[1]), "height_m": float(self.height),
                "floor_area_m2": area}

    def walkable(self, xy: np.ndarray, clearance: float = 0.3) -> np.ndarray:
        """bool [N]: points ``xy [N, 2]`` [m] inside the floor polygon and at least ``clearance`` [m] from the
        walls and from every inside object part that reaches below 1.8 m."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        poly = self.floor_polygon
        ok = points_in_polygon(xy, poly)
        ok &= distance_to_segments(xy, poly, np.roll(poly, -1, axis=0)) >= clearance
        for lo, hi, plans in self._walk_obstacles():
            near = np.flatnonzero(np.all((xy > lo - clearance) & (xy < hi + clearance), axis=1))
            if len(near):
                for plan in plans:
                    ok[near] &= distance_to_rect(xy[near], *plan) >= clearance
        return ok

    def _walk_obstacles(self) -> list:
        """[(lo [2], hi [2], [plan of each part reaching below WALKABLE_MAX_Z])] of the inside objects [m], made
        once: a walk's waypoint search asks ``walkable`` a few hundred times."""
        if self._obstacles is None:
            self._obstacles = []
            for o in self.objects:
                if not o.outside:
                    lo, hi = o.bounds()
                    plans = [p.plan() for p in o.parts if p.aabb()[0][2] < WALKABLE_MAX_Z]
                    self._obstacles.append((lo[:2], hi[:2], plans))
        return self._obstacles

    def gt_seed(self) -> int:
        return int(self.seed) if self.seed is not None else zlib.crc32(self.name.encode())

    def to_json(self) -> dict:
        return {"format_version": FORMAT_VERSION, "name": self.name, "seed": self.seed, "style": self.style,
                "dimensions": self.dimensions, "gt_spacing_m": self.gt_spacing,
                "materials": {g: m.to_json() for g, m in self.materials.items()},
                "meshes": [{"file": f"meshes/{g}.ply", "material": g} for g in self.materials],
                "objects": [o.to_json() for o in self.objects],
                "floor_polygon": [[float(a), float(b)] for a, b in self.floor_polygon],
                "structure": [p.to_json() | {"object": p.object} for p in self.structure],
                "air": [p.to_json() for p in self.air]}

    def save(self, out_dir, preview: bool = True) -> Path:
        """Write the scene folder (docs/CONTRACTS.md); returns its path. Overwrites the files it writes,
        removes nothing else."""
        out = Path(out_dir)
        (out / "meshes").mkdir(parents=True, exist_ok=True)
        for group, mesh in self.meshes.items():
            write_ply(out / "meshes" / f"{group}.ply", mesh.vertices, faces=mesh.faces)
        pts, nrm = self.ground_truth
        nrm = np.asarray(nrm, np.float32)
        write_ply(out / "ground_truth.ply", pts, nx=nrm[:, 0], ny=nrm[:, 1], nz=nrm[:, 2])
        (out / "room.json").write_text(json.dumps(self.to_json(), indent=1) + "\n")
        if preview:
            from scenes.preview import render_preview

            render_preview(self, out / "preview.png")
        return out


def _concatenate(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Concatenate without merging vertices (touching boxes stay separate closed surfaces)."""
    v = np.concatenate([m.vertices for m in meshes])
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    f = np.concatenate([m.faces + o for m, o in zip(meshes, offsets)])
    return trimesh.Trimesh(v, f, process=False)


def _box_faces(p: Part):
    """For the 6 faces of a box: (centre [3], normal [3], axis_a [3], axis_b [3], extent_a, extent_b)."""
    for ctr, n, a, b, la, lb, _ in p.faces():
        yield ctr, n, a, b, la, lb


def _face_samples(room: Room, faces: list, spacing: float, rng, air_offset: float):
    """(points float64 [M, 3], normals [M, 3], owner int [M]) of the jittered grids of ``faces`` [(part index,
    face of Part.faces)], in face order, those whose probe ``air_offset`` [m] out lies in the room. All faces at
    once (a room has thousands of small ones); the random draws are those of a face-by-face loop (ua then ub
    per face, from one stream), so the samples are too."""
    F = len(faces)
    ctr, nrm, ax_a, ax_b = (np.array([f[i] for _, f in faces], float).reshape(F, 3) for i in range(4))
    la, lb = (np.array([f[i] for _, f in faces], float) for i in (4, 5))
    na = np.maximum(1, np.ceil(la / spacing).astype(int))
    nb = np.maximum(1, np.ceil(lb / spacing).astype(int))
    size = na * nb
    start = np.concatenate([[0], np.cumsum(size)[:-1]])
    draws = rng.random(2 * int(size.sum()))
    f = np.repeat(np.arange(F), size)
    j = np.arange(len(f)) - start[f]
    ua = (j // nb[f] + draws[2 * start[f] + j]) / na[f] - 0.5          # meshgrid(ij) order: a slowest
    ub = (j % nb[f] + draws[2 * start[f] + size[f] + j]) / nb[f] - 0.5
    on = np.ones(len(f), bool)
    for i, (_, face) in enumerate(faces):
        if face[6] is not None:   # a non-rectangular face: keep the cells' samples inside its outline
            s = slice(start[i], start[i] + size[i])
            on[s] = points_in_polygon(np.stack([ua[s] * la[i], ub[s] * lb[i]], axis=1), face[6])
    f, ua, ub = f[on], ua[on], ub[on]
    q = ctr[f] + (ua * la[f])[:, None] * ax_a[f] + (ub * lb[f])[:, None] * ax_b[f]
    probe = q + air_offset * nrm[f]
    inside = np.zeros(len(q), bool)
    for c in range(0, len(q), 1 << 18):   # the crossing test holds [points, polygon corners] arrays
        s = slice(c, c + (1 << 18))
        inside[s] = points_in_polygon(probe[s, :2], room.floor_polygon)
    inside &= (probe[:, 2] > 0) & (probe[:, 2] < room.height)
    for box in room.air:
        inside |= box.contains(probe)
    owner = np.array([k for k, _ in faces], int)
    return q[inside], nrm[f[inside]], owner[f[inside]]


def sample_ground_truth(room: Room, spacing: float | None = None, contact_tol: float = 1e-3,
                        air_offset: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """Jittered-grid samples (one per ``spacing``² cell) on inward-visible part faces; see the module docstring.

    Returns (points float32 [M, 3] [m], outward unit normals float32 [M, 3]), deterministic given ``room.gt_seed()``.
    """
    spacing = room.gt_spacing if spacing is None else spacing
    rng = np.random.default_rng(room.gt_seed())
    solid = room.parts  # occluders include outside objects (a cabinet against the outside of a wall)
    outside = {id(p) for o in room.objects if o.outside for p in o.parts}
    faces = [(k, f) for k, p in enumerate(solid) if id(p) not in outside for f in p.faces()]
    P, N, part_of = _face_samples(room, faces, spacing, rng, air_offset)
    probe = P + air_offset * N
    keep = np.ones(len(P), bool)
    # covered (on or in another part), or facing another part closer than air_offset; points are sorted by x
    # so that each part only tests the points within its x extent
    for Q, tol in ((P, contact_tol), (probe, 0.0)):
        order = np.argsort(Q[:, 0], kind="stable")
        # sorted copies: each part's x window is a contiguous view of them, not a gather
        ys, zs, xs, owner = Q[order, 1], Q[order, 2], Q[order, 0], part_of[order]
        for k, p in enumerate(solid):
            lo, hi = p.aabb()
            a, b = np.searchsorted(xs, lo[0] - tol, "left"), np.searchsorted(xs, hi[0] + tol, "right")
            y, z = ys[a:b], zs[a:b]
            near = (y >= lo[1] - tol) & (y <= hi[1] + tol) & (z >= lo[2] - tol) & (z <= hi[2] + tol) & (owner[a:b] != k)
            idx = order[a:b][near]
            if len(idx):
                keep[idx[p.contains(Q[idx], tol)]] = False
    return P[keep].astype(np.float32), N[keep].astype(np.float32)
