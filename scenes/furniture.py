"""Furniture as multi-part solids, with the parts that matter at a 5 mm wavelength.

A flat face larger than a few wavelengths is a mirror at 60 GHz: a ray tracer returns its full specular
image whenever the radar stands on its normal. Real chairs, desks and shelves are not single slabs: a chair
is five round-ish legs, castors, a column, a cushion and a curved backrest; a shelf holds rows of books of
random widths and depths. So each builder here composes boxes and 8-sided prism cylinders
(``scenes.geometry.Part``), some tilted, and large flat metal planes stay only where real rooms have them
(steel cabinets and drawer fronts, whiteboards, the TV). Every part is traced geometry and gets diffuse
scatter points, so objects keep to a few hundred triangles (a chair: 26 parts, 584 triangles).

Every builder takes the footprint centre ``(x, y)`` on the floor and a ``yaw`` [rad]; in the object's own
frame x runs along its width, +y is its front and its back is at y = -depth/2, so an object "against a
wall" has its +y along the wall's inward normal. ``FOOTPRINTS`` gives the (width, depth) [m] of each
kind, which is what placement and walkability use. Dimensions are typical European office furniture
(desk 1.6 x 0.8 x 0.74 m, EN 527; office chair seat 0.42-0.53 m high, EN 1335; shelf 0.9 x 0.35 x 1.9 m;
steel cabinet 1.0 x 0.5 x 1.9 m). Builders that draw random details (the books on a shelf) take ``rng``;
without one they seed it from the object's name, so built-in rooms are fixed.

Material groups are those of ``scenes.materials``; what a real object is made of maps onto them through
``ROLE`` (plastic and paper have permittivities near chipboard's, 2.3-3; foliage is water-rich, stood in
for by wood), so a group added there later changes one line here.
"""

from __future__ import annotations

import zlib

import numpy as np

from scenes.geometry import Obj, Part

ROLE = {"steel": "metal", "plastic": "chipboard", "paper": "chipboard", "cardboard": "chipboard",
        "fabric": "upholstery", "foliage": "wood", "ceramic": "glass", "wood": "wood", "chipboard": "chipboard",
        "glass": "glass", "whiteboard": "whiteboard", "concrete": "concrete_pillar"}
HALF_PI = np.pi / 2


def P(role, center, size, yaw=0.0, pitch=0.0, roll=0.0, shape="box"):
    """A part in an object's frame: (material group, centre [3], size [3], dict of local rotation/shape)."""
    return (ROLE.get(role, role), center, size, {"yaw": yaw, "pitch": pitch, "roll": roll, "shape": shape})


def C(role, center, size, yaw=0.0, pitch=0.0, roll=0.0):
    """A cylinder part (axis along its own z; ``pitch = pi/2`` lays it along the object's x)."""
    return P(role, center, size, yaw, pitch, roll, "cylinder")


def rng_for(name: str, rng=None) -> np.random.Generator:
    return rng if rng is not None else np.random.default_rng(zlib.crc32(name.encode()))


def _place(name, kind, x, y, yaw, local_parts, z0=0.0) -> Obj:
    """Object from parts given in the object frame as (material, (cx, cy, cz), (sx, sy, sz)[, rotation])."""
    c, s = np.cos(yaw), np.sin(yaw)
    parts = []
    for material, (cx, cy, cz), size, *rot in local_parts:
        r = rot[0] if rot else {}
        wx, wy = x + c * cx - s * cy, y + s * cx + c * cy
        parts.append(Part(material, (float(wx), float(wy), float(cz + z0)), tuple(float(v) for v in size),
                          float(yaw + r.get("yaw", 0.0)), name, float(r.get("pitch", 0.0)), float(r.get("roll", 0.0)),
                          r.get("shape", "box")))
    return Obj(name, kind, parts)


def _legs(w, d, h, inset, dia, role="steel"):
    return [C(role, (sx * (w / 2 - inset), sy * (d / 2 - inset), h / 2), (dia, dia, h))
            for sx in (-1, 1) for sy in (-1, 1)]


def desk(name, x, y, yaw, w=1.6, d=0.8, h=0.74, top="chipboard", legs="steel", frame="four") -> Obj:
    """Top on four round steel legs with a rear rail, ``frame="T"``: two steel columns on floor feet
    (a sit-stand frame) with a cross beam, or ``frame="panel"``: a worksurface hung on a partition or cabinet
    by two steel brackets under its back edge (no legs: nothing that glints from the floor up)."""
    t = 0.025
    ps = [P(top, (0, 0, h - t / 2), (w, d, t))]
    if frame == "T":
        for sx in (-1, 1):
            ps += [P(legs, (sx * (w / 2 - 0.12), -0.05, (h - t) / 2), (0.07, 0.05, h - t)),
                   P(legs, (sx * (w / 2 - 0.12), 0, 0.02), (0.06, d - 0.06, 0.04)),
                   P(legs, (sx * (w / 2 - 0.12), 0, h - t - 0.02), (0.05, d - 0.12, 0.04))]
        ps.append(C(legs, (0, -0.05, h - t - 0.08), (0.05, 0.04, w - 0.3), pitch=HALF_PI))
    elif frame == "panel":
        ps += [P(legs, (sx * (w / 2 - 0.15), d / 2 - 0.2, h - t - 0.03), (0.03, 0.35, 0.06)) for sx in (-1, 1)]
    elif frame == "four":
        ps += _legs(w, d, h - t, 0.05, 0.05, legs)
        ps.append(C(legs, (0, -(d / 2 - 0.05), h - t - 0.06), (0.03, 0.03, w - 0.15), pitch=HALF_PI))
    else:
        raise ValueError(f"desk {name!r}: frame must be 'four', 'T' or 'panel', got {frame!r}")
    return _place(name, "desk", x, y, yaw, ps)


def table(name, x, y, yaw, w=1.4, d=0.8, h=0.75) -> Obj:
    t = 0.03
    ps = [P("wood", (0, 0, h - t / 2), (w, d, t))] + _legs(w, d, h - t, 0.06, 0.06, "wood")
    return _place(name, "table", x, y, yaw, ps)


def office_chair(name, x, y, yaw, back="upholstered", arms=True, base="plastic") -> Obj:
    """Five-star base of sloping round legs on castors, gas column, cushion with a rounded front edge, a
    backrest of five upright slats on a 0.4 m arc (reclined 10°) and, optionally, armrests. ``back="mesh"``:
    thinner slats with gaps (a mesh back lets most of the wave through). The front faces +y."""
    ps = [C(base, (0, 0, 0.085), (0.08, 0.08, 0.05))]
    for k in range(5):
        a = 2 * np.pi * k / 5 + np.pi / 2          # one leg straight ahead
        ca, sa = np.cos(a), np.sin(a)
        ps.append(C(base, (0.17 * ca, 0.17 * sa, 0.07), (0.035, 0.045, 0.30), yaw=a, pitch=HALF_PI + 0.12, roll=0.0))
        ps.append(C(base, (0.31 * ca, 0.31 * sa, 0.028), (0.05, 0.05, 0.022), yaw=a + HALF_PI, pitch=HALF_PI))
    ps += [C(base, (0, 0, 0.20), (0.055, 0.055, 0.18)), C("steel", (0, 0, 0.36), (0.028, 0.028, 0.14)),
           P("steel", (0, 0, 0.43), (0.20, 0.22, 0.04), roll=-0.26),   # its front faces the floor
           P("fabric", (0, -0.02, 0.48), (0.48, 0.40, 0.07), roll=0.04),
           C("fabric", (0, 0.19, 0.485), (0.075, 0.075, 0.48), pitch=HALF_PI)]
    thick, gap = (0.035, 0.002) if back == "upholstered" else (0.012, 0.012)
    radius, n = 0.40, 5
    width = 0.44 / n
    for k in range(n):
        phi = (k - (n - 1) / 2) * (width + gap) / radius
        cy = -0.24 + radius * (1 - np.cos(phi))
        ps.append(P("fabric", (radius * np.sin(phi), cy, 0.86), (width, thick, 0.50), yaw=phi, roll=0.17))
    ps.append(C(base, (0, -0.27, 0.58), (0.06, 0.03, 0.24), roll=0.2))
    if arms:
        for sx in (-1, 1):
            ps += [C(base, (sx * 0.26, -0.04, 0.60), (0.035, 0.035, 0.20)),
                   P(base, (sx * 0.26, -0.02, 0.715), (0.07, 0.24, 0.03))]
    return _place(name, "office_chair", x, y, yaw, ps)


def books_on_shelf(rng, w, d, z, gap, x0=0.0) -> list:
    """A row of books standing on a board at height ``z``: random widths, heights and depths against the
    back, a random fill of the board's width ``w`` (sometimes a storage box among them)."""
    ps, cx, end = [], -w / 2 + x0 + rng.uniform(0.0, 0.15), w / 2 - rng.uniform(0.0, 0.25)
    while cx < end:
        if rng.random() < 0.08:
            bw, bh, bd = min(rng.uniform(0.15, 0.3), end - cx), min(rng.uniform(0.12, 0.28), gap - 0.02), d - 0.03
            role = "cardboard"
        else:
            bw, bh, bd = rng.uniform(0.015, 0.07), min(rng.uniform(0.16, 0.32), gap - 0.02), rng.uniform(0.13, d - 0.04)
            role = "paper"
        if cx + bw > end:
            break
        ps.append(P(role, (cx + bw / 2, -d / 2 + 0.012 + bd / 2, z + bh / 2), (bw, bd, bh)))
        cx += bw + (rng.uniform(0.05, 0.2) if rng.random() < 0.1 else 0.0)
    return ps


def bookshelf(name, x, y, yaw, w=0.9, d=0.35, h=1.9, shelves=5, material="chipboard", rng=None, fill=0.8) -> Obj:
    """Open shelf (sides, back, boards); each board holds a row of books with probability ``fill``."""
    rng = rng_for(name, rng)
    t = 0.018
    ps = [P(material, (-(w - t) / 2, 0, h / 2), (t, d, h)), P(material, ((w - t) / 2, 0, h / 2), (t, d, h)),
          P(material, (0, -d / 2 + 0.005, h / 2), (w - 2 * t, 0.01, h))]
    pitch = (h - t) / shelves
    for k in range(shelves + 1):
        z = t / 2 + k * pitch
        ps.append(P(material, (0, 0.005, z), (w - 2 * t, d - 0.01, t)))
        if k < shelves and rng.random() < fill:
            ps += books_on_shelf(rng, w - 2 * t, d - 0.01, z + t / 2, pitch - t)
    return _place(name, "bookshelf", x, y, yaw, ps)


def metal_cabinet(name, x, y, yaw, w=1.0, d=0.5, h=1.9, z0=0.0) -> Obj:
    """Steel cabinet: a flat steel body (real cabinets are mirrors) with two door handles."""
    ps = [P("steel", (0, 0, h / 2), (w, d, h))]
    ps += [C("steel", (sx * 0.04, d / 2 + 0.02, h * 0.55), (0.015, 0.015, 0.18)) for sx in (-1, 1)]
    return _place(name, "metal_cabinet", x, y, yaw, ps, z0=z0)


def drawer_unit(name, x, y, yaw, w=0.8, d=0.5, h=1.3, drawers=4) -> Obj:
    """Steel carcass with separate drawer fronts (3 mm gaps) standing 1 cm proud, each with a bar handle."""
    ps = [P("steel", (0, -0.01, h / 2), (w, d - 0.02, h))]
    dh = (h - 0.05) / drawers
    for k in range(drawers):
        zc = 0.05 + dh * (k + 0.5)
        ps += [P("steel", (0, d / 2 - 0.01, zc), (w - 0.01, 0.02, dh - 0.003)),
               C("steel", (0, d / 2 + 0.015, zc + dh * 0.35), (0.015, 0.015, w * 0.7), pitch=HALF_PI)]
    return _place(name, "drawer_unit", x, y, yaw, ps)


def whiteboard(name, x, y, yaw, w=1.8, h=1.2, z0=0.9) -> Obj:
    """Enamelled steel board (flat, as real) in an aluminium frame with a pen tray."""
    ps = [P("whiteboard", (0, 0, z0 + h / 2), (w, 0.02, h)),
          P("steel", (0, 0.015, z0 + h + 0.01), (w + 0.02, 0.03, 0.02)),
          P("steel", (0, 0.015, z0 - 0.01), (w + 0.02, 0.03, 0.02)),
          P("steel", (0, 0.05, z0 - 0.03), (w * 0.6, 0.06, 0.02))]
    return _place(name, "whiteboard", x, y, yaw, ps)


def monitor(name, x, y, yaw, z0=0.74, w=0.60, h=0.36) -> Obj:
    """Flat screen (glass front, plastic back shell) tilted back 5°, on a neck and an oval steel foot."""
    zc = 0.12 + h / 2
    ps = [C("steel", (0, -0.02, 0.008), (0.24, 0.18, 0.016)),
          P("plastic", (0, -0.05, zc - 0.08), (0.05, 0.03, 0.26), roll=0.09),
          P("plastic", (0, -0.025, zc), (w - 0.04, 0.035, h - 0.04), roll=0.09),
          P("glass", (0, -0.003, zc), (w, 0.008, h), roll=0.09)]
    return _place(name, "monitor", x, y, yaw, ps, z0=z0)


def radiator(name, x, y, yaw, w=1.2) -> Obj:
    """Column radiator: upright steel tubes 6 cm apart between a top and a bottom header (its fins)."""
    n = max(2, int(w / 0.06))
    xs = (np.arange(n) - (n - 1) / 2) * (w - 0.05) / max(n - 1, 1)
    ps = [C("steel", (float(cx), 0, 0.40), (0.045, 0.07, 0.58)) for cx in xs]
    ps += [C("steel", (0, 0, z), (0.04, 0.04, w), pitch=HALF_PI) for z in (0.12, 0.68)]
    return _place(name, "radiator", x, y, yaw, ps)


def sofa(name, x, y, yaw, w=2.0, d=0.9) -> Obj:
    """Frame, three seat cushions and three reclined back cushions, two arms."""
    inner = w - 0.3
    ps = [P("fabric", (0, 0.05, 0.14), (inner, d - 0.1, 0.28)),
          P("fabric", (0, -d / 2 + 0.08, 0.42), (inner, 0.16, 0.84)),
          P("fabric", (-(w - 0.15) / 2, 0, 0.31), (0.15, d, 0.62)),
          P("fabric", ((w - 0.15) / 2, 0, 0.31), (0.15, d, 0.62))]
    cw = inner / 3
    for k in range(3):
        cx = (k - 1) * cw
        ps += [P("fabric", (cx, 0.08, 0.35), (cw - 0.01, d - 0.3, 0.14), roll=-0.04),
               P("fabric", (cx, -d / 2 + 0.24, 0.60), (cw - 0.01, 0.14, 0.42), roll=0.25)]
    return _place(name, "sofa", x, y, yaw, ps)


def pillar(name, x, y, height, side=0.4) -> Obj:
    return _place(name, "pillar", x, y, 0.0, [P("concrete", (0, 0, height / 2), (side, side, height))])


def waste_bin(name, x, y, yaw=0.0, dia=0.28, h=0.34) -> Obj:
    """Open plastic bin: eight thin walls splayed outwards 4° around a round bottom, no lid."""
    ps = [C("plastic", (0, 0, 0.005), (dia * 0.9, dia * 0.9, 0.01))]
    for k in range(8):
        a = 2 * np.pi * k / 8
        r = dia / 2 * np.cos(np.pi / 8)
        ps.append(P("plastic", (r * np.sin(a), -r * np.cos(a), h / 2 + 0.005),
                    (dia * np.sin(np.pi / 8), 0.004, h), yaw=a, roll=0.07))
    return _place(name, "waste_bin", x, y, yaw, ps)


def plant(name, x, y, yaw=0.0, rng=None, h=0.9) -> Obj:
    """Pot, stem and 9-14 irregular leaves (thin tilted plates of random size and direction)."""
    rng = rng_for(name, rng)
    ps = [C("ceramic", (0, 0, 0.13), (0.26, 0.26, 0.26)),
          C("foliage", (0, 0, 0.26 + (h - 0.3) / 2), (0.025, 0.025, h - 0.3))]
    for _ in range(int(rng.integers(9, 15))):
        a, z = rng.uniform(0, 2 * np.pi), rng.uniform(0.45, h - 0.15)
        ln, lw, elev = rng.uniform(0.15, 0.3), rng.uniform(0.04, 0.1), rng.uniform(-0.5, 1.0)
        r = 0.01 + ln / 2 * np.cos(elev)
        ps.append(P("foliage", (r * np.cos(a), r * np.sin(a), z + ln / 2 * np.sin(elev)), (ln, lw, 0.004), yaw=a,
                    pitch=-elev, roll=float(rng.uniform(-0.6, 0.6))))
    return _place(name, "plant", x, y, yaw, ps)


def tv(name, x, y, yaw, w=1.9, h=1.07, z0=1.29) -> Obj:
    """Wall-mounted flat TV: a glass screen on a steel back, 6 cm deep (a mirror, as real)."""
    ps = [P("steel", (0, -0.015, z0 + h / 2), (w - 0.02, 0.03, h - 0.02)),
          P("glass", (0, 0.01, z0 + h / 2), (w, 0.02, h))]
    return _place(name, "tv", x, y, yaw, ps)


# (width, depth) [m] of each kind's footprint in its own frame (what placement and walkability use).
FOOTPRINTS = {"desk": (1.6, 0.8), "table": (1.4, 0.8), "office_chair": (0.64, 0.64), "bookshelf": (0.9, 0.35),
              "metal_cabinet": (1.0, 0.54), "whiteboard": (1.8, 0.08), "radiator": (1.2, 0.10), "sofa": (2.0, 0.9),
              "pillar": (0.4, 0.4), "waste_bin": (0.3, 0.3), "plant": (0.5, 0.5)}
