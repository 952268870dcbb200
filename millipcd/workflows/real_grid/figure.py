"""compare.png: the depth image, the real and simulated radar images, their range profiles and the clouds
against the depth cloud, in the radar frame of the array centre."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from millipcd.workflows.real_grid.depth import crop, depth_image
from millipcd.workflows.real_grid.recording import R_MAX
from millipcd.workflows.real_grid.targets import target_places


def _front(image):
    """dB image [Ne, Na] (max over range) and its extent (az left..right, el bottom..top) [deg]."""
    g = image.grid
    m = image.magnitude.max(0).T
    db = 20 * np.log10(m / m.max() + 1e-12)
    az, el = np.degrees(g.azimuths), np.degrees(g.elevations)
    return db, (az[0], az[-1], el[0], el[-1])


def compare_figure(path, recording, real, sim, clouds, depth, profile, sim_profile, metrics) -> Path:
    """compare.png: depth image | real radar image | simulated radar image (front views, max over range, the
    camera's angles) over range profiles | top views of the real and simulated images | the network's
    output over the depth cloud."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hardware.depthcam import ZED_MINI_720P_FOCAL_PX

    d = depth_image(recording)
    h, w = d.shape
    f = ZED_MINI_720P_FOCAL_PX
    ext_cam = (np.degrees(np.arctan((w - 1) / 2 / f)), -np.degrees(np.arctan((w - 1) / 2 / f)),
               -np.degrees(np.arctan((h - 1) / 2 / f)), np.degrees(np.arctan((h - 1) / 2 / f)))
    # without a simulation its two panels go: depth | real | profiles over real top view | coarse | network
    sim_cols = sim is not None
    fig, grid = plt.subplots(2, 4 if sim_cols else 3, figsize=(19 if sim_cols else 14.5, 8.2))
    ax = np.empty((2, 4), dtype=object)
    top_cols = [0, 1, 2, 3] if sim_cols else [0, None, 1, 2]
    for row in range(2):
        cols = [0, 1, 2, 3] if sim_cols else [0, 1, None, 2]
        for k in range(4):
            c = (cols if row == 0 else top_cols)[k]
            ax[row, k] = grid[row, c] if c is not None else None
    im0 = ax[0, 0].imshow(np.clip(d, 0, 4.0), cmap="turbo", extent=ext_cam, aspect="auto", vmin=0.5, vmax=4.0)
    ax[0, 0].set_title("ZED Mini depth [m] (TV: no valid depth)")
    fig.colorbar(im0, ax=ax[0, 0], fraction=0.04)
    for k, (name, image) in enumerate((("real radar", real), ("simulated radar", sim))):
        a = ax[0, 1 + k]
        if image is None:
            continue
        db, ext = _front(image)
        a.imshow(db, origin="lower", extent=ext, cmap="jet", vmin=-30, vmax=0, aspect="auto")
        a.set_xlim(ext_cam[0], ext_cam[1])
        a.set_ylim(ext_cam[2], ext_cam[3])
        t = target_places(image)
        for tname, p in t.items():
            a.plot(p["azimuth_deg"], p["elevation_deg"], "w+", ms=12, mew=2)
            a.annotate(f"{tname} {p['range_m']:.2f} m", (p["azimuth_deg"], p["elevation_deg"]), color="w",
                       xytext=(-60 if p["azimuth_deg"] < -20 else 5, -12 if tname == "chair" else 6),
                       textcoords="offset points", fontsize=9)
        a.set_title(f"{name} image, max over range [dB]", fontsize=10)
    for a in (ax[0, 0], ax[0, 1], ax[0, 2]):
        if a is not None:
            a.set_xlabel("azimuth [deg] (left +)")
            a.set_ylabel("elevation [deg]")
            a.axvline(0, color="w", lw=0.5, alpha=0.5)
    # range profiles
    a = ax[0, 3]
    r, p = profile
    a.plot(r, 20 * np.log10(p / np.median(p)), label="real (centre position)")
    if sim_profile is not None:
        rs, ps = sim_profile
        a.plot(rs, 20 * np.log10(ps / np.median(ps)), label="simulated", alpha=0.8)
    a.set_xlim(0, 5)
    a.set_xlabel("range [m]")
    a.set_ylabel("dB over median")
    a.set_title("range profiles (one position, Hann)")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    # top views
    for k, (name, image) in enumerate((("real", real), ("simulated", sim))):
        a = ax[1, k]
        if image is None:
            continue
        g = image.grid
        m = image.magnitude.max(2)
        db = 20 * np.log10(m / m.max() + 1e-12)
        A, R = np.meshgrid(g.azimuths, g.ranges)
        a.pcolormesh(R * np.sin(A), R * np.cos(A), db, cmap="jet", vmin=-30, vmax=0, shading="auto")
        a.scatter(depth[:, 1], depth[:, 0], s=0.05, c="w", alpha=0.3)
        a.set_xlim(2.2, -2.2)
        a.set_ylim(0, R_MAX)
        a.set_aspect("equal")
        n = len(clouds.get("coarse" if k == 0 else "sim", []))
        a.set_title(f"{name} image from above ({n} points); depth: white", fontsize=9)
        a.set_xlabel("y [m] (left +)")
        a.set_ylabel("x [m] (boresight)")
    # clouds: coarse and dense over depth, top and side
    for k, (name, key) in enumerate((("coarse (aperture)", "coarse"), ("network (shipped weights)", "dense"))):
        a = ax[1, 2 + k]
        a.scatter(depth[:, 1], depth[:, 0], s=0.1, c="0.7", label="depth")
        if key in clouds:
            c = crop(clouds[key])
            sc = a.scatter(c[:, 1], c[:, 0], s=3 if key == "dense" else 8, c=c[:, 2], cmap="viridis",
                           vmin=-0.8, vmax=1.2)
            m = metrics.get(key, {})
            a.set_title(f"{name}: {len(c)} pts\nF@0.2 m {m.get('f_0.2', 0):.2f}, "
                        f"L1-ChD {m.get('l1_chamfer') or 0:.2f} m", fontsize=9)
            if key == "dense":
                fig.colorbar(sc, ax=a, fraction=0.04, label="z [m]")
        else:
            a.set_title(f"{name}: not run", fontsize=9)
        a.set_xlim(2.2, -2.2)
        a.set_ylim(0, R_MAX)
        a.set_aspect("equal")
        a.set_xlabel("y [m] (left +)")
    fig.suptitle(f"IWR6843ISK grid scan ({metrics['frames']} positions, {metrics['channels']} channels) vs its "
                 f"ZED Mini depth image; radar frame of the array centre, camera offset "
                 f"{[round(v * 100, 1) for v in metrics['camera_offset_m']]} cm", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=62)
    plt.close(fig)
    return Path(path)
