"""Random rooms from a seed: ``generate(seed, style="A"|"B")``.

Sizes follow the paper's Table 5 (length 1.9-13 m, width 1.9-8.5 m, height 2.8-4.8 m). Shapes: box
(60 %), L (25 %, rooms at least 4 x 4 m, one corner cut away) and corridor (15 %, 6-13 m x 1.9-2.5 m).
The two styles stand for two buildings (the paper's Section 6.2.3 trains on one and tests on another):

======== ===================================== =====================================================
         A: modern office                      B: older concrete building
======== ===================================== =====================================================
walls    plasterboard (0.1 m), one concrete    concrete (0.2 m) everywhere
         outer wall (0.25 m) with windows
floor    floorboard                            concrete
ceiling  suspended ceiling board, 2.8-3.2 m    concrete slab, 3.4-4.8 m
objects  desks (chipboard) with monitor and    wooden tables, sofas, wooden bookshelves, steel
         office chair, chipboard bookshelves,  lockers, concrete pillars (floor area > 30 m²),
         steel cabinets, whiteboards,          radiators
         radiators, waste bins
======== ===================================== =====================================================

Furniture (multi-part, ``scenes.furniture``) is placed by rejection sampling of footprints: inside the floor
polygon, 5 cm apart from each other, clear of a 1 m zone in front of each door and (for objects taller than
the sill) of a 0.6 m zone in front of each window. Objects that do not fit after 60 tries are skipped. The
same (seed, style) gives the same room bit for bit: the layout's random numbers come from
``numpy.random.default_rng([seed, style])``, the books on the shelves and the clutter (``scenes.clutter``:
small objects on desk and table tops and the floor, density ``clutter``) from ``default_rng([seed, style, 1])``,
so the density changes nothing else.
"""

from __future__ import annotations

import numpy as np

from scenes import furniture as F
from scenes.clutter import CLUTTER_DEFAULT, CLUTTER_KINDS, add_clutter
from scenes.geometry import Opening, build_shell, convex_overlap, points_in_polygon, rect_corners
from scenes.room import Room

STYLES = ("A", "B")
HEIGHT_RANGE = {"A": (2.8, 3.2), "B": (3.4, 4.8)}
FURNITURE = {"A": ("desk", "office_chair", "monitor", "bookshelf", "metal_cabinet", "whiteboard", "radiator",
                   "waste_bin"),
             "B": ("table", "sofa", "bookshelf", "metal_cabinet", "pillar", "radiator")}
KINDS = {style: kinds + CLUTTER_KINDS for style, kinds in FURNITURE.items()}   # what a room of the style may hold


def _polygon(rng, shape: str) -> np.ndarray:
    if shape == "corridor":
        L, W = rng.uniform(6.0, 13.0), rng.uniform(1.9, 2.5)
    else:
        L, W = rng.uniform(1.9, 13.0), rng.uniform(1.9, 8.5)
    L, W = round(L, 2), round(W, 2)
    if shape == "L" and L >= 4 and W >= 4:
        a, b = round(L * rng.uniform(0.3, 0.5), 2), round(W * rng.uniform(0.3, 0.5), 2)
        return np.array([[0, 0], [L, 0], [L, W - b], [L - a, W - b], [L - a, W], [0, W]], float)
    return np.array([[0, 0], [L, 0], [L, W], [0, W]], float)


class _Placer:
    """Keeps the footprints placed so far and tests new ones."""

    def __init__(self, poly: np.ndarray, gap: float = 0.05):
        self.poly, self.gap, self.taken = poly, gap, []  # taken: list of (corners [4, 2], blocks_windows)

    def fits(self, corners: np.ndarray, tall: bool) -> bool:
        c = corners.mean(axis=0)
        shrunk = c + (corners - c) * 0.999  # corners exactly on a wall still count as inside
        if not points_in_polygon(shrunk, self.poly).all():
            return False
        if points_in_polygon(self.poly, corners).any():  # a reflex corner of an L poking into the footprint
            return False
        return not any(convex_overlap(corners, t, self.gap) for t, only_tall in self.taken if tall or not only_tall)

    def take(self, corners: np.ndarray, only_blocks_tall: bool = False):
        self.taken.append((corners, only_blocks_tall))


def _edge_frame(poly, i):
    p0, p1 = poly[i], poly[(i + 1) % len(poly)]
    L = float(np.hypot(*(p1 - p0)))
    u = (p1 - p0) / L
    n_in = np.array([-u[1], u[0]])
    return p0, u, n_in, L, float(np.arctan2(-n_in[0], n_in[1]))


def _against_wall(rng, placer, poly, width, depth, tall, edge_weights, gap=0.01, tries=60):
    """(x, y, yaw) of a footprint with its back ``gap`` from a random wall, or None."""
    for _ in range(tries):
        i = int(rng.choice(len(poly), p=edge_weights))
        p0, u, n_in, L, yaw = _edge_frame(poly, i)
        if L < width + 0.1:
            continue
        s = rng.uniform(width / 2 + 0.05, L - width / 2 - 0.05)
        c = p0 + u * s + n_in * (gap + depth / 2)
        corners = rect_corners(c, (width, depth), yaw)
        if placer.fits(corners, tall):
            placer.take(corners)
            return float(c[0]), float(c[1]), yaw
    return None


def _free(rng, placer, poly, width, depth, tall, wall_clear=0.5, tries=60, yaw=None):
    lo, hi = poly.min(axis=0) + wall_clear, poly.max(axis=0) - wall_clear
    if np.any(hi <= lo):
        return None
    for _ in range(tries):
        c = rng.uniform(lo, hi)
        y = float(rng.choice([0.0, np.pi / 2])) if yaw is None else yaw
        corners = rect_corners(c, (width, depth), y)
        if placer.fits(corners, tall):
            placer.take(corners)
            return float(c[0]), float(c[1]), y
    return None


def generate(seed: int, style: str = "A", clutter: float = CLUTTER_DEFAULT) -> Room:
    """A random room; see the module docstring for what ``style`` changes. ``clutter``: the density of small
    objects (``scenes.clutter``; 0 = none, 1 = ``scenes.clutter.RATES``)."""
    if style not in STYLES:
        raise ValueError(f"style {style!r} is not one of {', '.join(STYLES)}")
    seed = int(seed)
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    if not clutter >= 0:
        raise ValueError(f"clutter density must be >= 0, got {clutter}")
    rng = np.random.default_rng([seed, STYLES.index(style)])
    details = np.random.default_rng([seed, STYLES.index(style), 1])   # books and clutter, apart from the layout
    shape = str(rng.choice(["box", "L", "corridor"], p=[0.6, 0.25, 0.15]))
    poly = _polygon(rng, shape)
    H = round(float(rng.uniform(*HEIGHT_RANGE[style])), 2)
    K = len(poly)
    lengths = np.hypot(*(np.roll(poly, -1, axis=0) - poly).T)

    # Openings: windows in the outer wall (edge 0, the longest side of every shape here), one door elsewhere.
    outer = 0
    openings, placer = [], _Placer(poly)
    n_win = max(1, min(3, int(lengths[outer] // 3)))
    slot = lengths[outer] / n_win
    sill = round(float(rng.uniform(0.8, 1.0)), 2)
    for k in range(n_win):
        w = min(round(float(rng.uniform(1.0, 1.8)), 2), slot - 0.4)
        if w < 0.5:
            continue
        s0 = round(k * slot + (slot - w) / 2, 3)
        openings.append(Opening(outer, s0, s0 + w, sill, min(sill + 1.4, H - 0.3), "window"))
    door_edges = [i for i in range(K) if i != outer and lengths[i] >= 1.3]
    door_edge = int(rng.choice(door_edges))
    s0 = round(float(rng.uniform(0.2, lengths[door_edge] - 1.1)), 3)
    openings.append(Opening(door_edge, s0, s0 + 0.9, 0.0, 2.1, "door"))
    for o in openings:  # keep-out zones in front of the openings
        p0, u, n_in, _, yaw = _edge_frame(poly, o.edge)
        depth = 1.0 if o.fill == "door" else 0.6
        c = p0 + u * 0.5 * (o.s0 + o.s1) + n_in * depth / 2
        placer.take(rect_corners(c, (o.s1 - o.s0 + 0.2, depth), yaw), only_blocks_tall=(o.fill == "window"))

    if style == "A":
        walls = ["concrete_wall" if i == outer else "plasterboard_wall" for i in range(K)]
        thick = [0.25 if i == outer else 0.10 for i in range(K)]
        structure, air = build_shell(poly, H, walls, thick, "floorboard", "ceiling_board", openings, 0.2, 0.05)
    else:
        structure, air = build_shell(poly, H, ["concrete_wall"] * K, [0.20] * K, "concrete_floor", "concrete_ceiling",
                                     openings, 0.2, 0.2)

    objects, count = [], {}

    def name(kind):
        count[kind] = count.get(kind, 0) + 1
        return f"{kind}_{count[kind]}"

    weights = lengths / lengths.sum()
    area = abs(0.5 * float(np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])))
    # Radiators under the windows first (they are lower than the sill).
    for o in openings:
        if o.fill == "window" and rng.random() < 0.8:
            p0, u, n_in, _, yaw = _edge_frame(poly, o.edge)
            w = min(1.2, o.s1 - o.s0)
            c = p0 + u * 0.5 * (o.s0 + o.s1) + n_in * 0.10
            corners = rect_corners(c, (w, 0.10), yaw)
            if placer.fits(corners, tall=False):
                placer.take(corners)
                objects.append(F.radiator(name("radiator"), float(c[0]), float(c[1]), yaw, w=w))
    n_wall = int(np.clip(round(area / 5), 1, 12))
    n_free = int(np.clip(round(area / 12), 0, 6))
    if style == "A":
        menu = [("workstation", 0.4), ("bookshelf", 0.2), ("metal_cabinet", 0.2), ("whiteboard", 0.1), ("waste_bin", 0.1)]
    else:
        menu = [("bookshelf", 0.35), ("metal_cabinet", 0.35), ("sofa", 0.3)]
    kinds, probs = [k for k, _ in menu], np.array([p for _, p in menu])
    for _ in range(n_wall):
        kind = str(rng.choice(kinds, p=probs))
        if kind == "workstation":  # desk + monitor + chair in front, placed as one footprint
            at = _against_wall(rng, placer, poly, 1.6, 0.8 + 0.05 + 0.6, tall=False, edge_weights=weights)
            if at:
                x, y, yaw = at
                fwd = np.array([-np.sin(yaw), np.cos(yaw)])
                back = np.array([x, y]) - fwd * (0.85 + 0.6 - 0.8) / 2  # desk centre
                objects.append(F.desk(name("desk"), *back, yaw))
                m = back - fwd * 0.2
                objects.append(F.monitor(name("monitor"), *m, yaw))
                ch = back + fwd * (0.4 + 0.05 + 0.3)
                objects.append(F.office_chair(name("office_chair"), *ch, yaw + np.pi))
        elif kind == "whiteboard":
            at = _against_wall(rng, placer, poly, 1.8, 0.02, tall=True, edge_weights=weights)
            if at:
                objects.append(F.whiteboard(name("whiteboard"), *at))
        else:
            w, d = F.FOOTPRINTS[kind]
            at = _against_wall(rng, placer, poly, w, d, tall=kind != "waste_bin", edge_weights=weights)
            if at:
                if kind == "bookshelf":
                    objects.append(F.bookshelf(name(kind), *at, material="chipboard" if style == "A" else "wood",
                                               rng=details))
                else:
                    objects.append(getattr(F, kind)(name(kind), *at))
    if style == "B" and area > 30:  # a row of pillars along the long axis
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        n_p = int(rng.integers(1, 4))
        for k in range(n_p):
            c = np.array([lo[0] + (hi[0] - lo[0]) * (k + 1) / (n_p + 1), lo[1] + (hi[1] - lo[1]) * rng.uniform(0.35, 0.65)])
            corners = rect_corners(c, (0.4, 0.4), 0.0)
            if placer.fits(corners, tall=True):
                placer.take(corners)
                objects.append(F.pillar(name("pillar"), float(c[0]), float(c[1]), H))
    for _ in range(n_free):
        if style == "A":
            at = _free(rng, placer, poly, 1.65, 3.0, tall=False)  # two desks back to back, chairs in front
            if at:
                x, y, yaw = at
                fwd = np.array([-np.sin(yaw), np.cos(yaw)])
                for sgn in (1, -1):
                    dc = np.array([x, y]) + sgn * fwd * 0.41
                    objects.append(F.desk(name("desk"), *dc, yaw if sgn > 0 else yaw + np.pi))
                    objects.append(F.office_chair(name("office_chair"), *(dc + sgn * fwd * 0.75), yaw + (np.pi if sgn > 0 else 0)))
        else:
            kind = str(rng.choice(["table", "sofa"]))
            w, d = F.FOOTPRINTS[kind]
            at = _free(rng, placer, poly, w, d, tall=False)
            if at:
                objects.append(getattr(F, kind)(name(kind), *at))
    keep_out = [t for t, only_tall in placer.taken[:len(openings)] if not only_tall]   # the doors' zones
    objects += add_clutter(objects, poly, details, clutter, keep_out)
    room = Room(f"gen_{style}_{seed}", poly, H, structure, objects, air, seed=seed, style=style)
    return room
