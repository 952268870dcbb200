"""The loading behind ``millipcd view``: any PLY or capture file -> named clouds (+ radar trajectory) ->
PNG (:func:`millipcd.viz.render_clouds`) and/or the interactive page (:mod:`millipcd.viewer`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from millipcd.viewer import write_viewer_html

_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"


def clouds_of_file(path, frames=None, image: bool = True, progress: bool = True):
    """Named clouds and trajectory of a PLY or capture file, for viewing.

    A point cloud file (PLY, or PCD/NPZ/CSV by extension, e.g. ``hw parse-uart -o``) gives ``{stem: xyz}``. A capture gives its ground truth (if stored), its coarse backprojection
    cloud (``image_capture``, frames ``frames``; skipped when ``image`` is False) and its trajectory.
    Returns ``(clouds: dict[str, float32 [N, 3]], trajectory: float64 [F, 3] or None)`` [m].
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if path.is_dir():
        raise ValueError(f"{path}: is a directory, expected a .ply or .capture.h5 file")
    if path.suffix.lower() in (".pcd", ".npz", ".csv"):
        from millipcd.pointcloud import PointCloud

        return {_stem(path): PointCloud.load(path).xyz}, None
    with open(path, "rb") as f:
        magic = f.read(8)
    if magic.startswith(b"ply"):
        from millipcd.pointcloud import read_ply

        try:
            xyz, _ = read_ply(path)
        except (ValueError, OSError):
            raise
        except Exception as e:  # read_ply's trimesh fallback fails with KeyError etc. on malformed files
            raise ValueError(f"{path}: unreadable PLY file ({type(e).__name__}: {e})") from None
        return {_stem(path): xyz}, None
    if magic != _HDF5_MAGIC:
        raise ValueError(f"{path}: neither a PLY file nor an HDF5 capture (expected .ply or .capture.h5)")
    from millipcd.capture import Capture

    with Capture.open(path) as cap:
        clouds = {} if cap.ground_truth is None else {"ground truth": cap.ground_truth}
        if image and cap.num_frames:
            from millipcd.imaging.pipeline import image_capture

            clouds["coarse (backprojection)"] = image_capture(cap, frames=frames, progress=progress).xyz
        trajectory = np.asarray(cap.world_T_radar[:, :3, 3], dtype=np.float64)
    if not clouds:
        clouds["radar positions"] = trajectory.astype(np.float32)  # nothing else to show: show the path
    return clouds, trajectory


def _stem(path: Path) -> str:
    name = path.name
    for suffix in (".capture.h5", ".h5", ".hdf5", ".ply", ".pcd", ".npz", ".csv"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return path.stem


def view_files(paths, png=None, html_path=None, frames=None, image: bool = True, progress: bool = True):
    """Render one or more PLY/capture files side by side: PNG (``render_clouds``) and, if ``html_path``,
    the interactive page. PNG defaults to ``<first input without extension>.png`` next to it.
    Returns ``(png path, html path or None, clouds dict)``."""
    from millipcd.viz import render_clouds

    paths = [Path(p) for p in paths]
    clouds, trajectory = {}, None
    for p in paths:
        these, traj = clouds_of_file(p, frames=frames, image=image, progress=progress)
        for name, xyz in these.items():
            key = name if name not in clouds else f"{_stem(p)}: {name}"
            clouds[key] = xyz
        trajectory = traj if trajectory is None else trajectory
    title = ", ".join(p.name for p in paths)
    png = Path(png) if png else paths[0].with_name(_stem(paths[0]) + ".png")
    render_clouds(clouds, png, title=title, trajectory=trajectory)
    if html_path:
        html_path = write_viewer_html(clouds, html_path, title=title, trajectory=trajectory)
    return png, html_path, clouds
