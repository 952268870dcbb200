"""The loading behind ``millipcd view``: any PLY or capture file -> named clouds (+ radar trajectory) ->
PNG (:func:`millipcd.viz.render_clouds`) and/or the interactive page (:mod:`millipcd.viewer`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from millipcd.viewer import write_viewer_html

_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"


def clouds_of_file(path, frames=None, image: bool = True, progress: bool = True, with_poses: bool = False):
    """Named clouds and trajectory of a PLY or capture file, for viewing.

    A point cloud file (PLY, or PCD/NPZ/CSV by extension, e.g. ``hw parse-uart -o``) gives
    ``{stem: PointCloud}`` (its attributes, e.g. snr_db, intensity, frame, colour the viewer). A capture gives
    its ground truth (if stored), its coarse backprojection cloud (``image_capture``, frames ``frames``;
    skipped when ``image`` is False) and its trajectory.
    Returns ``(clouds: dict[str, float32 [N, 3] | PointCloud], trajectory: float64 [F, 3] or None)`` [m], and
    with ``with_poses`` the poses float64 [F, 4, 4] (world_T_radar) [m] as a third item.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if path.is_dir():
        raise ValueError(f"{path}: is a directory, expected a .ply or .capture.h5 file")
    if path.suffix.lower() in (".pcd", ".npz", ".csv"):
        from millipcd.pointcloud import PointCloud

        cloud = PointCloud.load(path)
        return ({_stem(path): cloud}, None, None) if with_poses else ({_stem(path): cloud}, None)
    with open(path, "rb") as f:
        magic = f.read(8)
    if magic.startswith(b"ply"):
        from millipcd.ply import read_ply
        from millipcd.pointcloud import PointCloud

        try:
            xyz, attrs = read_ply(path)
        except (ValueError, OSError):
            raise
        except Exception as e:  # read_ply's trimesh fallback fails with KeyError etc. on malformed files
            raise ValueError(f"{path}: unreadable PLY file ({type(e).__name__}: {e})") from None
        cloud = PointCloud(xyz, attrs)
        return ({_stem(path): cloud}, None, None) if with_poses else ({_stem(path): cloud}, None)
    if magic != _HDF5_MAGIC:
        raise ValueError(f"{path}: neither a PLY file nor an HDF5 capture (expected .ply or .capture.h5)")
    from millipcd.capture import Capture

    with Capture.open(path) as cap:
        clouds = {} if cap.ground_truth is None else {"ground truth": cap.ground_truth}
        if image and cap.num_frames:
            from millipcd.imaging.pipeline import image_capture

            clouds["coarse (backprojection)"] = image_capture(cap, frames=frames, progress=progress)
        poses = np.asarray(cap.world_T_radar, dtype=np.float64)
        trajectory = poses[:, :3, 3]
    if not clouds:
        clouds["radar positions"] = trajectory.astype(np.float32)  # nothing else to show: show the path
    return (clouds, trajectory, poses) if with_poses else (clouds, trajectory)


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
    clouds, trajectory, poses = {}, None, None
    for p in paths:
        these, traj, T = clouds_of_file(p, frames=frames, image=image, progress=progress, with_poses=True)
        for name, xyz in these.items():
            key = name if name not in clouds else f"{_stem(p)}: {name}"
            clouds[key] = xyz
        trajectory, poses = (traj, T) if trajectory is None else (trajectory, poses)
    title = ", ".join(p.name for p in paths)
    png = Path(png) if png else paths[0].with_name(_stem(paths[0]) + ".png")
    render_clouds(clouds, png, title=title, trajectory=trajectory)
    if html_path:
        html_path = write_viewer_html(clouds, html_path, title=title, trajectory=trajectory, poses=poses)
    return png, html_path, clouds
