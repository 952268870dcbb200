"""Geometry of rooms: oriented convex parts (boxes and prism cylinders), rectilinear floor polygons, walls
with openings, and the 2-D tests used for placement and walkability. numpy and trimesh only.

Conventions: world frame, metres, z up, floor at z = 0. A part is ``center [3]``, ``size [3]`` (extent
along its own x, y, z), ``yaw`` [rad] about +z and optionally ``pitch``, ``roll`` (a leg lying along a
radius, a tilted book) and ``shape`` "cylinder". Floor polygons are counter-clockwise ``[K, 2]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh


CYLINDER_SECTIONS = 8  # sides of the prism that stands for a cylinder (a leg, a column, a mug)
SHAPES = ("box", "cylinder")


@dataclass
class Part:
    """One convex solid of a room, labelled with its material group and the object it belongs to.

    ``shape`` "box": extents ``size`` along the part's own x, y, z; "cylinder": an upright prism of
    ``CYLINDER_SECTIONS`` sides inscribed in the ellipse of diameters ``size[0]``, ``size[1]``, of length
    ``size[2]`` along its own z. Orientation: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` [rad] (part frame ->
    world); ``pitch = roll = 0`` (the default, and every part of the older room folders) is a box turned
    about the vertical only.
    """

    material: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0
    object: str = ""
    pitch: float = 0.0
    roll: float = 0.0
    shape: str = "box"

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise ValueError(f"part of {self.object!r}: shape {self.shape!r} is not one of {', '.join(SHAPES)}")

    @property
    def upright(self) -> bool:
        """True for a box turned about z only (the fast exact paths of footprint, aabb and ground truth)."""
        return self.shape == "box" and self.pitch == 0.0 and self.roll == 0.0

    def rotation(self) -> np.ndarray:
        """float64 [3, 3]: part frame -> world (columns: the part's axes in the world)."""
        cy, sy = np.cos(self.yaw), np.sin(self.yaw)
        cp, sp = np.cos(self.pitch), np.sin(self.pitch)
        cr, sr = np.cos(self.roll), np.sin(self.roll)
        rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
        ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])
        rx = np.array([[1.0, 0, 0], [0, cr, -sr], [0, sr, cr]])
        return rz @ ry @ rx

    def mesh(self) -> trimesh.Trimesh:
        """Closed convex mesh with outward normals (a box: 8 vertices / 12 triangles, so a wall's inner face
        points into the room; a cylinder: 2 n vertices / 4 n - 4 triangles, n = CYLINDER_SECTIONS)."""
        return trimesh.Trimesh(self.vertices(), _BOX_FACES if self.shape == "box" else _PRISM_FACES, process=False)

    def vertices(self) -> np.ndarray:
        """float64 [V, 3] world vertices of ``mesh()`` [m], without building the mesh."""
        if self.shape == "box":
            v = _BOX_VERTICES * np.asarray(self.size, float)     # trimesh.creation.box's vertices, faces below
        else:
            v = _prism_local(self.size)
        return v @ self.rotation().T + np.asarray(self.center, float)

    def volume(self) -> float:
        """[m³] of the mesh (the prism for a cylinder)."""
        sx, sy, sz = self.size
        if self.shape == "box":
            return float(sx * sy * sz)
        n = CYLINDER_SECTIONS
        return float(0.5 * n * np.sin(2 * np.pi / n) * (sx / 2) * (sy / 2) * sz)

    def to_local(self, p: np.ndarray) -> np.ndarray:
        """World points ``[N, 3]`` -> part frame (origin at the centre, axes along the part)."""
        d = p - np.asarray(self.center)
        if self.upright:
            c, s = np.cos(self.yaw), np.sin(self.yaw)
            return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
        return d @ self.rotation()

    def contains(self, p: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """bool [N]: points ``[N, 3]`` inside the part grown by ``tol`` [m] on every side (a cylinder: its
        prism with both diameters grown by 2 ``tol``)."""
        q = self.to_local(p)
        h = np.asarray(self.size) / 2 + tol
        if self.shape == "box":
            q = np.abs(q)
            return (q[:, 0] <= h[0]) & (q[:, 1] <= h[1]) & (q[:, 2] <= h[2])
        u = (q[:, :2] / np.maximum(h[:2], 1e-12)) @ _PRISM_MID_NORMALS.T      # [N, n] in the unit-circle frame
        return (u.max(axis=1) <= np.cos(np.pi / CYLINDER_SECTIONS)) & (np.abs(q[:, 2]) <= h[2])

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds (lo [3], hi [3]) [m]."""
        if self.upright:
            c, s = abs(np.cos(self.yaw)), abs(np.sin(self.yaw))
            sx, sy, sz = self.size
            h = np.array([c * sx + s * sy, s * sx + c * sy, sz]) / 2
            return np.asarray(self.center) - h, np.asarray(self.center) + h
        v = self.vertices()
        return v.min(axis=0), v.max(axis=0)

    def plan(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(centre [2], size [2], yaw): the rectangle, turned by ``yaw``, that bounds the part seen from above."""
        if self.upright:
            return np.asarray(self.center[:2], float), np.asarray(self.size[:2], float), float(self.yaw)
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        d = self.vertices()[:, :2] - np.asarray(self.center[:2])
        q = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)
        mid = 0.5 * (q.min(axis=0) + q.max(axis=0))
        ctr = np.asarray(self.center[:2]) + np.array([c * mid[0] - s * mid[1], s * mid[0] + c * mid[1]])
        return ctr, q.max(axis=0) - q.min(axis=0), float(self.yaw)

    def footprint(self) -> np.ndarray:
        """Corners ``[4, 2]`` of the part's bounding rectangle seen from above (:meth:`plan`)."""
        return rect_corners(*self.plan())

    def faces(self):
        """The planar faces: (centre [3], outward normal [3], axis_a [3], axis_b [3], extent_a, extent_b,
        outline) per face, ``outline`` None for a full ``extent_a`` x ``extent_b`` rectangle, else the face's
        convex outline ``[K, 2]`` in (a, b) coordinates about the centre (the caps of a cylinder)."""
        if self.shape == "box":
            if self.upright:
                c, s = np.cos(self.yaw), np.sin(self.yaw)
                R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            else:
                R = self.rotation()
            ex, ey, ez = R[:, 0], R[:, 1], R[:, 2]
            sx, sy, sz = self.size
            ctr = np.asarray(self.center, float)
            for axis, half, a, b, la, lb in ((ex, sx / 2, ey, ez, sy, sz), (ey, sy / 2, ex, ez, sx, sz),
                                             (ez, sz / 2, ex, ey, sx, sy)):
                for sign in (1.0, -1.0):
                    yield ctr + sign * half * axis, sign * axis, a, b, la, lb, None
            return
        R, ctr = self.rotation(), np.asarray(self.center, float)
        ring = _prism_local(self.size)[:CYLINDER_SECTIONS, :2]
        hz = self.size[2] / 2
        for k in range(CYLINDER_SECTIONS):
            p0, p1 = ring[k], ring[(k + 1) % CYLINDER_SECTIONS]
            d = p1 - p0
            L = float(np.hypot(*d))
            a, n = np.array([d[0], d[1], 0.0]) / L, np.array([d[1], -d[0], 0.0]) / L
            mid = np.array([(p0[0] + p1[0]) / 2, (p0[1] + p1[1]) / 2, 0.0])
            yield ctr + R @ mid, R @ n, R @ a, R[:, 2], L, 2 * hz, None
        for sign in (1.0, -1.0):
            yield ctr + sign * hz * R[:, 2], sign * R[:, 2], R[:, 0], R[:, 1], self.size[0], self.size[1], ring

    def to_json(self) -> dict:
        d = {"material": self.material, "center": [float(v) for v in self.center],
             "size": [float(v) for v in self.size], "yaw": float(self.yaw)}
        if not self.upright:  # older room folders carry none of these keys
            d |= {"pitch": float(self.pitch), "roll": float(self.roll), "shape": self.shape}
        return d


def _prism_faces(n: int) -> np.ndarray:
    """Triangles of the prism of :func:`_prism_local`: two per side, a fan of n - 2 per cap, outward."""
    k = np.arange(n)
    k1 = (k + 1) % n
    sides = np.concatenate([np.stack([k, k1, n + k1], 1), np.stack([k, n + k1, n + k], 1)])
    j = np.arange(1, n - 1)
    top = np.stack([np.full(n - 2, n), n + j, n + j + 1], 1)
    bottom = np.stack([np.zeros(n - 2, int), j + 1, j], 1)
    return np.concatenate([sides, top, bottom])


def _prism_local(size) -> np.ndarray:
    """Vertices ``[2 n, 3]`` of the n-sided prism in the part frame: the bottom ring, then the top ring."""
    n = CYLINDER_SECTIONS
    v = np.empty((2 * n, 3))
    v[:n, :2] = v[n:, :2] = _PRISM_RING * (size[0] / 2, size[1] / 2)
    v[:n, 2], v[n:, 2] = -size[2] / 2, size[2] / 2
    return v


_PRISM_FACES = _prism_faces(CYLINDER_SECTIONS)
_PRISM_RING = np.stack([np.cos(2 * np.pi * np.arange(CYLINDER_SECTIONS) / CYLINDER_SECTIONS),
                        np.sin(2 * np.pi * np.arange(CYLINDER_SECTIONS) / CYLINDER_SECTIONS)], 1)   # unit circle [n, 2]
_UNIT_BOX = trimesh.creation.box()    # extents (1, 1, 1): vertices at +-0.5
_BOX_VERTICES, _BOX_FACES = np.array(_UNIT_BOX.vertices), np.array(_UNIT_BOX.faces)
_PRISM_MID_NORMALS = np.stack([np.cos(2 * np.pi * (np.arange(CYLINDER_SECTIONS) + 0.5) / CYLINDER_SECTIONS),
                               np.sin(2 * np.pi * (np.arange(CYLINDER_SECTIONS) + 0.5) / CYLINDER_SECTIONS)], 1)


@dataclass
class Opening:
    """A hole in wall ``edge`` (index of the polygon edge): ``s0..s1`` along the edge from its start vertex
    and ``z0..z1`` [m]. ``fill``: "window" (a glass pane mid-wall), "door" (a wooden leaf flush with the
    inner face) or "gap" (nothing: a doorway into the void)."""

    edge: int
    s0: float
    s1: float
    z0: float
    z1: float
    fill: str = "window"


@dataclass
class Obj:
    """A piece of furniture (or a structural item) made of parts; ``outside`` marks objects beyond the walls."""

    name: str
    kind: str
    parts: list[Part] = field(default_factory=list)
    outside: bool = False

    def to_json(self) -> dict:
        lo, hi = self.bounds()
        return {"name": self.name, "kind": self.kind, "outside": self.outside,
                "bounds": [[float(v) for v in lo], [float(v) for v in hi]],
                "parts": [p.to_json() for p in self.parts]}

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds (lo [3], hi [3]) of all parts [m]."""
        b = [p.aabb() for p in self.parts]
        return np.min([lo for lo, _ in b], axis=0), np.max([hi for _, hi in b], axis=0)


def rect_corners(center, size, yaw) -> np.ndarray:
    """Corners ``[4, 2]`` (counter-clockwise) of a rectangle ``size [2]`` centred at ``center [2]``, rotated by ``yaw``."""
    hx, hy = size[0] / 2, size[1] / 2
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = np.cos(yaw), np.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + np.asarray(center, float)[:2]


def convex_overlap(a: np.ndarray, b: np.ndarray, margin: float = 0.0) -> bool:
    """Separating-axis test of two convex polygons ``[K, 2]``: True if they overlap or are closer than ``margin``
    along every edge normal (a conservative gap test, exact for ``margin = 0``)."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for e in edges:
            n = np.array([-e[1], e[0]]) / (np.hypot(*e) + 1e-12)
            pa, pb = a @ n, b @ n
            if pa.max() + margin <= pb.min() or pb.max() + margin <= pa.min():
                return False
    return True


def points_in_polygon(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """bool [N]: crossing-number test of points ``[N, 2]`` against a simple polygon ``[K, 2]`` (boundary: either)."""
    x, y = xy[:, 0:1], xy[:, 1:2]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    straddle = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (np.count_nonzero(straddle & (x < xc), axis=1) % 2) == 1


def distance_to_segments(xy: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance [m] ``[N]`` from points ``[N, 2]`` to the nearest of segments ``a[S, 2] -> b[S, 2]``."""
    d = b - a
    t = np.einsum("nsk,sk->ns", xy[:, None, :] - a[None], d) / np.maximum(np.einsum("sk,sk->s", d, d), 1e-12)
    t = np.clip(t, 0.0, 1.0)
    closest = a[None] + t[..., None] * d[None]
    return np.linalg.norm(xy[:, None, :] - closest, axis=2).min(axis=1)


def distance_to_rect(xy: np.ndarray, center, size, yaw) -> np.ndarray:
    """Distance [m] ``[N]`` from points ``[N, 2]`` to a filled rectangle (0 inside)."""
    c, s = np.cos(yaw), np.sin(yaw)
    d = xy - np.asarray(center, float)[:2]
    q = np.abs(np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)) - np.asarray(size[:2]) / 2
    return np.linalg.norm(np.maximum(q, 0.0), axis=1)


def polygon_area(poly: np.ndarray) -> float:
    """Signed area [m²] (positive for counter-clockwise)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def check_rectilinear(poly: np.ndarray, where: str = "floor_polygon") -> np.ndarray:
    """Validate a counter-clockwise, axis-aligned polygon ``[K, 2]``; return it as float64."""
    poly = np.asarray(poly, float)
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 4:
        raise ValueError(f"{where}: expected [K>=4, 2] vertices, got shape {poly.shape}")
    d = np.roll(poly, -1, axis=0) - poly
    if np.any((np.abs(d[:, 0]) > 1e-9) & (np.abs(d[:, 1]) > 1e-9)) or np.any(np.hypot(d[:, 0], d[:, 1]) < 1e-6):
        raise ValueError(f"{where}: every edge must be axis-aligned and non-empty")
    if polygon_area(poly) <= 0:
        raise ValueError(f"{where}: vertices must be counter-clockwise")
    return poly


def rectangles_of(poly: np.ndarray) -> list[tuple[float, float, float, float]]:
    """Disjoint axis-aligned rectangles ``(x0, y0, x1, y1)`` whose union is the rectilinear polygon ``poly``
    (horizontal bands between consecutive vertex y values)."""
    ys = np.unique(poly[:, 1])
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    vertical = np.abs(x0 - x1) < 1e-12
    rects = []
    for ya, yb in zip(ys[:-1], ys[1:]):
        ym = 0.5 * (ya + yb)
        hit = vertical & ((np.minimum(y0, y1) < ym) & (np.maximum(y0, y1) > ym))
        xs = np.sort(x0[hit])
        for xa, xb in zip(xs[0::2], xs[1::2]):
            rects.append((float(xa), float(ya), float(xb), float(yb)))
    return rects


def build_shell(poly: np.ndarray, height: float, wall_materials: list[str], wall_thickness: list[float],
                floor_material: str, ceiling_material: str, openings: list[Opening],
                floor_thickness: float = 0.2, ceiling_thickness: float = 0.1) -> tuple[list[Part], list[Part]]:
    """Walls (outside the polygon, thickness outwards, openings cut out), floor and ceiling slabs.

    Returns ``(parts, air)``: the solid parts, and "air" boxes (the window and doorway reveals inside the
    wall thickness) that count as room interior when deciding which surfaces are visible from inside.
    Walls run from ``-floor_thickness`` to ``height + ceiling_thickness`` so that they seal the slab edges;
    at convex corners each wall is extended by its neighbour's thickness to close the corner.
    """
    poly = check_rectilinear(poly)
    K = len(poly)
    parts: list[Part] = []
    air: list[Part] = []
    z_lo, z_hi = -floor_thickness, height + ceiling_thickness
    for i in range(K):
        p0, p1 = poly[i], poly[(i + 1) % K]
        L = float(np.hypot(*(p1 - p0)))
        u = (p1 - p0) / L
        n = np.array([u[1], -u[0]])  # outward (the interior is on the left of a CCW edge)
        t = wall_thickness[i]
        prev_u = poly[i] - poly[i - 1]
        next_u = poly[(i + 2) % K] - p1
        convex_start = prev_u[0] * u[1] - prev_u[1] * u[0] > 0
        convex_end = u[0] * next_u[1] - u[1] * next_u[0] > 0
        s_lo = -wall_thickness[i - 1] if convex_start else 0.0
        s_hi = L + (wall_thickness[(i + 1) % K] if convex_end else 0.0)
        yaw = float(np.arctan2(u[1], u[0]))
        mine = sorted([o for o in openings if o.edge == i], key=lambda o: o.s0)

        def box(material, sa, sb, za, zb, da=0.0, db=None, name=f"wall{i}", into=parts):
            db = t if db is None else db
            if sb - sa < 1e-9 or zb - za < 1e-9:
                return
            c2 = p0 + u * (0.5 * (sa + sb)) + n * (0.5 * (da + db))
            into.append(Part(material, (float(c2[0]), float(c2[1]), 0.5 * (za + zb)),
                             (sb - sa, db - da, zb - za), yaw, name))

        s = s_lo
        for o in mine:
            if not (0 <= o.s0 < o.s1 <= L and 0 <= o.z0 < o.z1 <= height):
                raise ValueError(f"opening on wall {i} ({o.s0}..{o.s1} m, {o.z0}..{o.z1} m) is outside the wall "
                                 f"(length {L:.3f} m, height {height:.3f} m)")
            box(wall_materials[i], s, o.s0, z_lo, z_hi)
            box(wall_materials[i], o.s0, o.s1, z_lo, o.z0)
            box(wall_materials[i], o.s0, o.s1, o.z1, z_hi)
            if o.fill == "window":
                pane = MATERIAL_THICKNESS_GLASS
                box("glass", o.s0, o.s1, o.z0, o.z1, 0.5 * (t - pane), 0.5 * (t + pane), name=f"window{i}")
                box("air", o.s0, o.s1, o.z0, o.z1, 0.0, 0.5 * (t - pane), into=air)
            elif o.fill == "door":
                box("wood", o.s0, o.s1, o.z0, o.z1, 0.0, 0.04, name=f"door{i}")
            elif o.fill == "gap":
                box("air", o.s0, o.s1, o.z0, o.z1, 0.0, t, into=air)
            else:
                raise ValueError(f"opening fill {o.fill!r} is not one of window, door, gap")
            s = o.s1
        box(wall_materials[i], s, s_hi, z_lo, z_hi)
    for j, (xa, ya, xb, yb) in enumerate(rectangles_of(poly)):
        cx, cy = 0.5 * (xa + xb), 0.5 * (ya + yb)
        parts.append(Part(floor_material, (cx, cy, -floor_thickness / 2), (xb - xa, yb - ya, floor_thickness), 0.0, f"floor{j}"))
        parts.append(Part(ceiling_material, (cx, cy, height + ceiling_thickness / 2), (xb - xa, yb - ya, ceiling_thickness),
                          0.0, f"ceiling{j}"))
    return parts, air


MATERIAL_THICKNESS_GLASS = 0.006  # [m] geometric pane thickness, the same as the glass preset
