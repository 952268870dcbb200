"""``preview.png``: a top view and a cut-away perspective view of a room, coloured by material."""

from __future__ import annotations

import numpy as np
import trimesh


def render_preview(room, path, dpi: int = 110) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch, Polygon
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    mats = room.materials
    fig = plt.figure(figsize=(13, 5.6))
    top = fig.add_subplot(1, 2, 1)
    inside = [p for p in room.structure if not p.object.startswith("ceiling")]
    furniture = [p for o in room.objects for p in o.parts]
    # top view: lower parts first so that desk tops cover their legs
    for p in sorted(inside + furniture, key=lambda p: p.center[2] + p.size[2] / 2):
        top.add_patch(Polygon(p.footprint(), closed=True, facecolor=mats[p.material].color, edgecolor="k", lw=0.3))
    top.plot(*np.vstack([room.floor_polygon, room.floor_polygon[:1]]).T, "k--", lw=0.8)
    for o in room.objects:
        c = np.mean([p.center[:2] for p in o.parts], axis=0)
        top.text(c[0], c[1], o.name, fontsize=6, ha="center", va="center", color="crimson" if o.outside else "k")
    lo, hi = room.bounds
    top.set_xlim(lo[0] - 0.2, hi[0] + 0.2)
    top.set_ylim(lo[1] - 0.2, hi[1] + 0.2)
    top.set_aspect("equal")
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    d = room.dimensions
    top.set_title(f"{room.name}: {d['length_m']:.2f} x {d['width_m']:.2f} x {d['height_m']:.2f} m (top view)")
    top.legend(handles=[Patch(color=m.color, label=f"{g} ({m.itu})") for g, m in mats.items()], fontsize=6,
               loc="upper left", bbox_to_anchor=(1.0, 1.0))

    ax = fig.add_subplot(1, 2, 2, projection="3d")
    azim, elev = -60.0, 32.0
    view = np.array([np.cos(np.deg2rad(azim)), np.sin(np.deg2rad(azim))])  # horizontal direction towards the camera
    centre = room.floor_polygon.mean(axis=0)
    tris, cols = [], []
    for p in inside + furniture:
        is_wall = p.object.startswith(("wall", "window", "door"))
        if is_wall and np.dot(np.asarray(p.center[:2]) - centre, view) > 0:
            continue  # cut away the walls between the camera and the room
        m = p.mesh()
        # small triangles so that mplot3d's painter's sort gets the occlusion nearly right
        v, f = trimesh.remesh.subdivide_to_size(m.vertices, m.faces, max_edge=0.4)
        m = trimesh.Trimesh(v, f, process=False)
        tris.append(m.triangles)
        cols += [mats[p.material].color] * len(m.faces)
    pc = Poly3DCollection(np.concatenate(tris), facecolors=cols, edgecolors=(0, 0, 0, 0.15), linewidths=0.2)
    ax.add_collection3d(pc)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(0, room.height)
    ax.set_box_aspect(hi - lo)
    ax.view_init(elev=elev, azim=azim)
    ax.set_title("perspective (ceiling and near walls cut away)")
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def render_gallery(objects, path, columns: int = 4, dpi: int = 55) -> None:
    """One shaded 3-D view per entry of ``objects`` (each an ``Obj`` or a list of them), titled by kind."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    rows = int(np.ceil(len(objects) / columns))
    fig = plt.figure(figsize=(4 * columns, 4 * rows))
    light = np.array([0.3, 0.6, 0.75])
    for i, group in enumerate(objects):
        group = group if isinstance(group, (list, tuple)) else [group]
        ax = fig.add_subplot(rows, columns, i + 1, projection="3d")
        tris = np.concatenate([p.mesh().triangles for o in group for p in o.parts])       # [T, 3, 3]
        n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        shade = 0.35 + 0.65 * np.clip(n @ light / (np.linalg.norm(n, axis=1) + 1e-12), 0, 1)
        ax.add_collection3d(Poly3DCollection(tris, facecolors=np.c_[shade * 0.5, shade * 0.6, shade * 0.9],
                                             edgecolors=(0, 0, 0, 0.3), linewidths=0.2))
        lo, hi = tris.reshape(-1, 3).min(axis=0), tris.reshape(-1, 3).max(axis=0)
        c, r = (lo + hi) / 2, (hi - lo).max() / 2
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_zlim(c[2] - r, c[2] + r)
        ax.view_init(20, 60)
        faces = sum(len(p.mesh().faces) for o in group for p in o.parts)
        ax.set_title(f"{', '.join(dict.fromkeys(o.kind for o in group))} ({faces} triangles)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
