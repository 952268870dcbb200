"""Clutter: the small objects of a lived-in room, on desk and table tops and on the floor.

Real offices return energy from everywhere in the field of view because they are full of small
scatterers (books, boxes, mugs, bags, cables); a room of bare furniture is a few mirrors in an empty box.
:func:`add_clutter` places such objects, each a few parts (``scenes.furniture`` builders and the small
ones here), with expected counts proportional to ``density`` (1.0 = ``RATES``):

============ ===================================== ============================================
where        what                                  expected count at density 1
============ ===================================== ============================================
desk, table  book stacks, cardboard boxes, mugs,   ``RATES["top"]`` per m² of top (a 1.6 x 0.8 m
             bottles, plastic storage containers,  desk: 3.8)
             keyboards, paper stacks
floor        cardboard boxes, bags, bins, plants,  ``RATES["floor"]`` per m of wall (a 5 x 4 m
             book stacks; kept 2-40 cm from a      room: 4.5), some under desks
             wall or under a desk
floor        cables (lying segments from a desk)   ``RATES["cable"]`` per desk or table
============ ===================================== ============================================

Placement is rejection sampling (``TRIES`` per object): an object stands exactly on its support (the
top's upper face or the floor), inside the floor polygon, clear of the keep-out rectangles (doors), and
its footprint is 1 cm clear of every part of the room whose height range overlaps its own (so a bag
fits under a desk top but not into a desk leg, a mug not into a monitor's foot). Objects that do not fit
are skipped. Deterministic given ``rng``; ``scenes.generate`` draws it from its own seed, apart from the
furniture's, so the density changes the clutter only.
"""

from __future__ import annotations

import numpy as np

from scenes import furniture as F
from scenes.furniture import C, P, _place
from scenes.geometry import Obj, convex_overlap, points_in_polygon

RATES = {"top": 3.0, "floor": 0.25, "cable": 0.6}
# scenes.generate's density; fitted on the grid office (``fit_density``, ``scenes.grid_office.CLUTTER_SEEN``)
CLUTTER_DEFAULT = 1.0
TRIES = 25
CLEAR = 0.01              # [m] gap to other parts
TOP_KINDS = {"desk", "table"}


def book_stack(name, x, y, yaw, rng):
    ps, z = [], 0.0
    for _ in range(int(rng.integers(2, 6))):
        w, d, t = rng.uniform(0.15, 0.24), rng.uniform(0.2, 0.3), rng.uniform(0.01, 0.04)
        ps.append(P("paper", (rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01), z + t / 2), (w, d, t),
                    yaw=float(rng.uniform(-0.2, 0.2))))
        z += t
    return _place(name, "book_stack", x, y, yaw, ps)


def box(name, x, y, yaw, rng, size=None, open_top=None):
    """Cardboard box (closed, or open with its flaps tilted out)."""
    w, d, h = size if size is not None else (rng.uniform(0.2, 0.5), rng.uniform(0.15, 0.4), rng.uniform(0.1, 0.4))
    open_top = bool(rng.random() < 0.4) if open_top is None else open_top
    if not open_top:
        return _place(name, "box", x, y, yaw, [P("cardboard", (0, 0, h / 2), (w, d, h))])
    t = 0.005
    ps = [P("cardboard", (0, 0, t / 2), (w, d, t)),
          P("cardboard", (0, -d / 2 + t / 2, h / 2), (w, t, h)), P("cardboard", (0, d / 2 - t / 2, h / 2), (w, t, h)),
          P("cardboard", (-w / 2 + t / 2, 0, h / 2), (t, d - 2 * t, h)),
          P("cardboard", (w / 2 - t / 2, 0, h / 2), (t, d - 2 * t, h))]
    return _place(name, "box", x, y, yaw, ps)


def container(name, x, y, yaw, rng, size=None):
    """Open plastic storage box with something inside (a smaller box)."""
    w, d, h = size if size is not None else (rng.uniform(0.3, 0.55), rng.uniform(0.2, 0.4), rng.uniform(0.1, 0.25))
    t = 0.004
    ps = [P("plastic", (0, 0, t / 2), (w, d, t)),
          P("plastic", (0, -d / 2 + t / 2, h / 2), (w, t, h)), P("plastic", (0, d / 2 - t / 2, h / 2), (w, t, h)),
          P("plastic", (-w / 2 + t / 2, 0, h / 2), (t, d - 2 * t, h)),
          P("plastic", (w / 2 - t / 2, 0, h / 2), (t, d - 2 * t, h)),
          P("cardboard", (rng.uniform(-0.2, 0.2) * w, 0, t + h * 0.3), (w * 0.4, d * 0.6, h * 0.6))]
    return _place(name, "container", x, y, yaw, ps)


def mug(name, x, y, yaw, rng):
    return _place(name, "mug", x, y, yaw, [C("ceramic", (0, 0, 0.05), (0.08, 0.08, 0.10)),
                                           P("ceramic", (0.05, 0, 0.05), (0.02, 0.01, 0.06))])


def bottle(name, x, y, yaw, rng):
    h = rng.uniform(0.18, 0.3)
    return _place(name, "bottle", x, y, yaw, [C("plastic", (0, 0, h * 0.4), (0.07, 0.07, h * 0.8)),
                                              C("plastic", (0, 0, h * 0.9), (0.03, 0.03, h * 0.2))])


def keyboard(name, x, y, yaw, rng):
    return _place(name, "keyboard", x, y, yaw, [P("plastic", (0, 0, 0.016), (0.44, 0.14, 0.024), roll=0.05)])


def paper_stack(name, x, y, yaw, rng):
    turn = float(rng.uniform(-0.3, 0.3))
    return _place(name, "paper", x, y, yaw, [P("paper", (0, 0, 0.01), (0.21, 0.30, 0.02), yaw=turn)])


def bag(name, x, y, yaw, rng):
    """Soft bag: a body and a rounded top (a lying cylinder), straps left out."""
    w, d, h = rng.uniform(0.3, 0.45), rng.uniform(0.12, 0.22), rng.uniform(0.25, 0.4)
    return _place(name, "bag", x, y, yaw, [P("fabric", (0, 0, h / 2), (w, d, h), yaw=float(rng.uniform(-0.1, 0.1))),
                                           C("fabric", (0, 0, h), (d, d, w), pitch=F.HALF_PI)])


def bin_(name, x, y, yaw, rng):
    return F.waste_bin(name, x, y, yaw, dia=float(rng.uniform(0.22, 0.32)), h=float(rng.uniform(0.28, 0.38)))


def plant(name, x, y, yaw, rng):
    return F.plant(name, x, y, yaw, rng=rng, h=float(rng.uniform(0.6, 1.2)))


# kind: (builder, footprint half-diagonal bound [m] for placement, weight on tops, weight on the floor)
KINDS = {"book_stack": (book_stack, 0.22, 0.2, 0.1), "box": (box, 0.32, 0.15, 0.35), "mug": (mug, 0.07, 0.2, 0.0),
         "bottle": (bottle, 0.05, 0.1, 0.05), "container": (container, 0.34, 0.1, 0.1),
         "keyboard": (keyboard, 0.24, 0.1, 0.0), "paper": (paper_stack, 0.2, 0.15, 0.0),
         "bag": (bag, 0.27, 0.0, 0.2), "waste_bin": (bin_, 0.18, 0.0, 0.1), "plant": (plant, 0.4, 0.0, 0.1)}
CLUTTER_KINDS = tuple(KINDS) + ("cable",)


def cable(name, start, rng, segments=None, dia=0.008, path=None):
    """A cable lying on the floor: straight segments (lying cylinders) along ``path`` [K, 2] if given, else a
    random walk from ``start`` [2]."""
    if path is None:
        pts, heading = [np.asarray(start, float)], rng.uniform(0, 2 * np.pi)
        for _ in range(int(rng.integers(3, 7)) if segments is None else segments):
            heading += rng.uniform(-0.8, 0.8)
            pts.append(pts[-1] + rng.uniform(0.2, 0.6) * np.array([np.cos(heading), np.sin(heading)]))
        path = np.array(pts)
    path = np.asarray(path, float)
    ps = []
    for p, q in zip(path[:-1], path[1:]):
        m, d = 0.5 * (p + q), q - p
        ps.append(C("plastic", (float(m[0]), float(m[1]), dia / 2), (dia, dia, float(np.hypot(*d)) + dia),
                    yaw=float(np.arctan2(d[1], d[0])), pitch=F.HALF_PI))
    return _place(name, "cable", 0.0, 0.0, 0.0, ps)


class _Space:
    """The parts already in the room, as arrays for quick rejection: (aabb lo [N, 3], hi [N, 3], plans)."""

    def __init__(self, objects):
        self.parts = [p for o in objects if not o.outside for p in o.parts]
        b = [p.aabb() for p in self.parts]
        self.lo = np.array([lo for lo, _ in b]).reshape(-1, 3)
        self.hi = np.array([hi for _, hi in b]).reshape(-1, 3)
        self.plans = [None] * len(self.parts)

    def add(self, obj: Obj):
        for p in obj.parts:
            lo, hi = p.aabb()
            self.parts.append(p)
            self.lo, self.hi = np.vstack([self.lo, lo]), np.vstack([self.hi, hi])
            self.plans.append(None)

    def clear(self, obj: Obj) -> bool:
        """True if no part of ``obj`` comes within CLEAR of a part already placed (seen from above, among
        the parts whose height ranges overlap; touching the support below is allowed)."""
        for p in obj.parts:
            lo, hi = p.aabb()
            near = np.flatnonzero(np.all((self.lo[:, :2] < hi[:2] + CLEAR) & (self.hi[:, :2] > lo[:2] - CLEAR), axis=1)
                                  & (self.lo[:, 2] < hi[2] - 1e-4) & (self.hi[:, 2] > lo[2] + 1e-4))
            mine = p.footprint()
            for k in near:
                if self.plans[k] is None:
                    self.plans[k] = self.parts[k].footprint()
                if convex_overlap(mine, self.plans[k], CLEAR):
                    return False
        return True


def _inside(obj: Obj, poly: np.ndarray, keep_out) -> bool:
    for p in obj.parts:
        corners = p.footprint()
        c = corners.mean(axis=0)
        if not points_in_polygon(c + (corners - c) * 0.999, poly).all() or points_in_polygon(poly, corners).any():
            return False
        if any(convex_overlap(corners, k, 0.0) for k in keep_out):
            return False
    return True


def lift(obj: Obj, z: float) -> Obj:
    """``obj`` moved up by ``z`` [m] (in place; returned for chaining)."""
    for p in obj.parts:
        p.center = (p.center[0], p.center[1], p.center[2] + z)
    return obj


def _kind(rng, col):
    names = [k for k in KINDS if KINDS[k][col] > 0]
    w = np.array([KINDS[k][col] for k in names])
    return names[int(rng.choice(len(names), p=w / w.sum()))]


def _tops(objects) -> list:
    """The top (largest horizontal part) of every desk and table of ``objects`` inside the room."""
    return [max(o.parts, key=lambda p: p.size[0] * p.size[1]) for o in objects
            if o.kind in TOP_KINDS and not o.outside]


def expected_counts(objects, poly, density: float = 1.0) -> dict[str, float]:
    """Expected clutter counts ``{"top", "floor", "cable"}`` that :func:`add_clutter` draws at ``density`` for
    furniture ``objects`` in floor polygon ``poly [K, 2]`` (before placements that do not fit are skipped)."""
    tops = _tops(objects)
    area = sum(float(p.size[0] * p.size[1]) for p in tops)
    walls = float(np.hypot(*(np.roll(poly, -1, axis=0) - poly).T).sum())
    return {"top": density * RATES["top"] * area, "floor": density * RATES["floor"] * walls,
            "cable": density * RATES["cable"] * len(tops)}


def fit_density(observed: dict[str, int], expected: dict[str, float]) -> tuple[float, float]:
    """(density, standard error): the maximum-likelihood common factor of Poisson counts ``observed`` whose
    means at density 1 are ``expected`` (same keys): sum(observed) / sum(expected), error sqrt(n) / sum."""
    n, m = float(sum(observed.values())), float(sum(expected[k] for k in observed))
    if m <= 0:
        raise ValueError("fit_density: the expected counts sum to zero (no desk, table or wall)")
    return n / m, np.sqrt(max(n, 1.0)) / m


def add_clutter(objects, poly, rng, density: float = CLUTTER_DEFAULT, keep_out=()) -> list[Obj]:
    """Clutter objects for a room of furniture ``objects`` (not modified) and floor polygon ``poly [K, 2]``;
    ``keep_out``: rectangles ``[4, 2]`` to leave free (in front of doors). Returns the new objects, named
    ``KIND_clutter_N``; see the module docstring."""
    if not density >= 0:
        raise ValueError(f"clutter density must be >= 0, got {density}")
    space, out, count = _Space(objects), [], {}

    def name(kind):
        count[kind] = count.get(kind, 0) + 1
        return f"{kind}_clutter_{count[kind]}"

    def try_place(kind, sample_xy, z):
        builder, reach = KINDS[kind][0], KINDS[kind][1]
        for _ in range(TRIES):
            xy = sample_xy(reach)
            if xy is None:
                return
            o = lift(builder(name(kind), float(xy[0]), float(xy[1]), float(rng.uniform(0, 2 * np.pi)), rng), z)
            if _inside(o, poly, keep_out) and space.clear(o):
                space.add(o)
                out.append(o)
                return
            count[kind] -= 1

    tops = _tops(objects)
    for top in tops:
        ctr, size, yaw = top.plan()
        z = top.center[2] + top.size[2] / 2
        c, s = np.cos(yaw), np.sin(yaw)

        def on_top(reach, ctr=ctr, size=size, c=c, s=s):
            half = size / 2 - reach
            if np.any(half <= 0):
                return None
            u = rng.uniform(-half, half)
            return ctr + np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])

        for _ in range(int(rng.poisson(density * RATES["top"] * size[0] * size[1]))):
            try_place(_kind(rng, 2), on_top, z)
    edges = np.roll(poly, -1, axis=0) - poly
    lengths = np.hypot(edges[:, 0], edges[:, 1])

    def near_wall(reach):
        i = int(rng.choice(len(poly), p=lengths / lengths.sum()))
        u = edges[i] / lengths[i]
        n_in = np.array([-u[1], u[0]])
        return poly[i] + u * rng.uniform(0, lengths[i]) + n_in * (reach + rng.uniform(0.02, 0.4))

    for _ in range(int(rng.poisson(density * RATES["floor"] * lengths.sum()))):
        try_place(_kind(rng, 3), near_wall, 0.0)
    for top in tops:
        for _ in range(int(rng.poisson(density * RATES["cable"]))):
            for _ in range(TRIES):
                start = np.asarray(top.center[:2]) + rng.uniform(-0.3, 0.3, 2)
                o = cable(name("cable"), start, rng)
                if _inside(o, poly, keep_out) and space.clear(o):
                    space.add(o)
                    out.append(o)
                    break
                count["cable"] -= 1
    return out

