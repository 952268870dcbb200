"""Which ground-truth points a radar moving along a trajectory could see (the paper's "visible ground
truth", Section 5.1): inside the field of view of at least one pose, within range, and not occluded
(the segment from the radar to the point hits no surface first; ray cast against the room mesh).

Strategy, so that ~750 poses x ~10^5 points take seconds:
1. Key poses: walking along the trajectory, a pose becomes a new key pose when it has moved more than
   ``position_tolerance`` [m] or turned more than ``angle_tolerance_deg`` from the last key pose; the
   other poses are represented by their key pose (a 50 fps hand-held scan has ~5-20x fewer key poses).
   The field-of-view edges are thus exact to within the tolerance.
2. For each key pose, only points not yet known to be visible are tested (a list that shrinks as they are
   seen): field of view and range first (cheap, vectorised), then one ray per remaining candidate from the
   radar to the point, except where the triangle that occluded the point from an earlier key pose surely
   still does (``_still_occluded``).
Rays use trimesh's ``RayMeshIntersector``: Embree (package ``embreex``, ~2-3 M rays/s) when installed,
else trimesh's pure-numpy engine, which is ~200x slower (fine for tests, slow for full patches).
"""

from __future__ import annotations

import numpy as np
import trimesh

# The project's one field-of-view test (numpy only; hardware.importer uses it too). Re-exported here.
from millipcd.radar import in_field_of_view  # noqa: F401


def key_poses(poses: np.ndarray, position_tolerance: float = 0.05, angle_tolerance_deg: float = 2.0) -> np.ndarray:
    """Indices ``[K]`` of the key poses of ``poses float64 [F, 4, 4]`` (see the module docstring)."""
    keep = [0]
    cos_tol = np.cos(np.deg2rad(angle_tolerance_deg))
    for i in range(1, len(poses)):
        ref = poses[keep[-1]]
        moved = np.linalg.norm(poses[i, :3, 3] - ref[:3, 3]) > position_tolerance
        # rotation angle between the two orientations: trace(R_a^T R_b) = 1 + 2 cos(theta)
        turned = (np.trace(ref[:3, :3].T @ poses[i, :3, :3]) - 1) / 2 < cos_tol
        if moved or turned:
            keep.append(i)
    return np.asarray(keep)


def _intersector(mesh: trimesh.Trimesh):
    try:
        from trimesh.ray.ray_pyembree import RayMeshIntersector  # needs the embreex package

        return RayMeshIntersector(mesh)
    except ImportError:
        return trimesh.ray.ray_triangle.RayMeshIntersector(mesh)


def unoccluded(intersector, origin: np.ndarray, points: np.ndarray, eps: float = 0.01) -> np.ndarray:
    """bool [M]: no surface lies between ``origin [3]`` and ``points [M, 3]`` closer than ``eps`` [m] to the point
    (points lie on surfaces themselves, so their own surface is hit at their own distance)."""
    return _first_hits(intersector, origin, points, eps)[0]


def _first_hits(intersector, origin: np.ndarray, points: np.ndarray, eps: float = 0.01):
    """(unoccluded bool [M] as :func:`unoccluded`, index int [M] of the triangle that occludes each point, -1
    where none does)."""
    tri = np.full(len(points), -1)
    if len(points) == 0:
        return np.zeros(0, bool), tri
    d = points - origin
    dist = np.linalg.norm(d, axis=1)
    d = d / dist[:, None]
    origins = np.broadcast_to(origin, d.shape).copy()
    loc, ray_idx, tri_idx = intersector.intersects_location(origins, d, multiple_hits=False)
    first = np.full(len(points), np.inf)
    if len(ray_idx):
        first[ray_idx] = np.linalg.norm(loc - origins[ray_idx], axis=1)
        tri[ray_idx] = tri_idx
    free = first >= dist - eps
    tri[free] = -1
    return free, tri


# A triangle that occluded a point from one key pose is tried first from the next (it usually still does; a ray
# cast costs ~10x this test). It decides only where it is certain, far from its edges and from the tolerance,
# beyond the ray caster's float32 error: what it calls occluded, the ray cast would have too.
_SURE_BARY, _SURE_T = 1e-4, 1e-4   # barycentric margin; distance margin [m]


def _still_occluded(triangles: np.ndarray, origin: np.ndarray, points: np.ndarray, eps: float) -> np.ndarray:
    """bool [M]: triangle ``triangles[i] [3, 3]`` surely crosses the segment from ``origin`` to ``points[i]``
    more than ``eps`` [m] before the point (Moller-Trumbore, float64)."""
    d = points - origin
    dist = np.linalg.norm(d, axis=1)
    d = d / dist[:, None]
    v0 = triangles[:, 0]
    e1, e2 = triangles[:, 1] - v0, triangles[:, 2] - v0
    pvec = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pvec)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tvec = origin - v0
    u = np.einsum("ij,ij->i", tvec, pvec) * inv
    qvec = np.cross(tvec, e1)
    v = np.einsum("ij,ij->i", d, qvec) * inv
    t = np.einsum("ij,ij->i", e2, qvec) * inv
    m = _SURE_BARY
    return ok & (u >= m) & (v >= m) & (u + v <= 1 - m) & (t > _SURE_T) & (t < dist - eps - _SURE_T)


def visible_points(room_or_mesh, poses: np.ndarray, fov=(60.0, 30.0), max_range: float = 10.0, points: np.ndarray | None = None,
                   *, position_tolerance: float = 0.05, angle_tolerance_deg: float = 2.0, eps: float = 0.01,
                   progress: bool = False) -> np.ndarray:
    """bool [M]: which ``points`` a radar at any of ``poses float64 [F, 4, 4]`` (world_T_radar) could see.

    ``room_or_mesh``: a ``Room`` (occluders: all its meshes; ``points`` default: ``room.ground_truth[0]``) or a
    ``trimesh.Trimesh`` (then ``points float [M, 3]`` is required). ``fov = (azimuth, elevation)`` half-angles
    [deg]; ``max_range`` [m]; tolerances as in the module docstring.
    """
    if isinstance(room_or_mesh, trimesh.Trimesh):
        mesh = room_or_mesh
        if points is None:
            raise ValueError("visible_points: points are required when a mesh (not a Room) is given")
    else:
        mesh = room_or_mesh.mesh()
        if points is None:
            points = room_or_mesh.ground_truth[0]
    points = np.asarray(points, np.float64).reshape(-1, 3)
    points32 = points.astype(np.float32)  # the field-of-view test is the hot loop; float32 halves its cost
    poses = np.asarray(poses, np.float64)
    if poses.ndim == 2:
        poses = poses[None]
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"visible_points: poses must be [F, 4, 4], got {poses.shape}")
    visible = np.zeros(len(points), bool)
    if len(points) == 0 or len(poses) == 0:
        return visible
    inter = _intersector(mesh)
    keys = key_poses(poses, position_tolerance, angle_tolerance_deg)
    it = keys
    if progress:
        from tqdm import tqdm

        it = tqdm(keys, desc="visibility", unit="pose")
    # the points not yet seen, their float32 copies and the triangle that last occluded each (-1: none yet) shrink
    # as points are seen (no pass over all M per pose)
    todo, todo32, blocker = np.arange(len(points)), points32, np.full(len(points), -1)
    triangles = np.asarray(mesh.triangles, np.float64)
    for k in it:
        if len(todo) == 0:
            break
        origin = poses[k, :3, 3]
        cand = np.flatnonzero(in_field_of_view(todo32, poses[k], fov, max_range))
        known = np.flatnonzero(blocker[cand] >= 0)
        k_idx = cand[known]
        cast_mask = np.ones(len(cand), bool)
        cast_mask[known[_still_occluded(triangles[blocker[k_idx]], origin, points[todo[k_idx]], eps)]] = False
        cast = cand[cast_mask]
        free, tri = _first_hits(inter, origin, points[todo[cast]], eps)
        blocker[cast] = tri
        seen = cast[free]
        if len(seen):
            visible[todo[seen]] = True
            rest = np.ones(len(todo), bool)
            rest[seen] = False
            todo, todo32, blocker = todo[rest], todo32[rest], blocker[rest]
    return visible
