"""A scan as a rerun recording (``millipcd view --rrd OUT.rrd``; extra ``millipcd[rerun]``, package rerun-sdk).

Scrub through a capture in rerun's viewer (``rerun OUT.rrd``): on the timelines ``frame`` (index) and
``time`` (the capture's t [s]), per frame:

- ``world/radar``: the radar's pose (Transform3D of ``world_T_radar``), with ``world/radar/fov`` its field of
  view (``millipcd.radar.FIELD_OF_VIEW_DEG``, to 2 m; static, in the radar frame: +x boresight);
- ``world/coarse``: that frame's coarse backprojection points (``image_capture``, frame mode) [m, world];
- ``radar/range_profile``: the frame's range profile, mean over the virtual channels [dBFS]
  (:func:`millipcd.radar_views.range_profile_dbfs`), one bar per range bin of ``radar/range_bins_m``;

and static: ``world/ground_truth`` (the capture's), ``world/trajectory`` (the radar path) and, for every
point cloud file given, ``world/<its name>`` (e.g. the dense cloud of ``reconstruct``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _rerun():
    try:
        import rerun as rr
    except ImportError:
        raise ValueError("--rrd needs the rerun SDK: pip install 'millipcd[rerun]' (or rerun-sdk)") from None
    return rr


def _fov_lines(fov_deg, length: float = 2.0) -> list[np.ndarray]:
    """float32 [2, 3] segments from the radar to the corners of its field of view, and the far rectangle."""
    ty, tz = np.tan(np.deg2rad(fov_deg[0])), np.tan(np.deg2rad(fov_deg[1]))
    corners = [np.array([1.0, sy * ty, sz * tz]) for sy, sz in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
    corners = [length * c / np.linalg.norm(c) for c in corners]
    rays = [np.stack([np.zeros(3), c]) for c in corners]
    rim = [np.stack([corners[i], corners[(i + 1) % 4]]) for i in range(4)]
    return [s.astype(np.float32) for s in rays + rim]


def write_rrd(files, out, frames=None, image: bool = True, progress: bool = True) -> dict:
    """Write the rerun recording ``out`` of captures and point cloud files ``files`` (see the module).

    ``frames``: captures' frames to log (a slice or "A:B"; default all); ``image``: also image the coarse
    points. Returns {entity path: number of frames or points logged}."""
    rr = _rerun()
    from millipcd.capture import Capture
    from millipcd.pointcloud import PointCloud
    from millipcd.radar import FIELD_OF_VIEW_DEG
    from millipcd.radar_views import range_profile_dbfs
    from millipcd.view import _stem

    out = Path(out)
    if out.suffix.lower() != ".rrd":
        raise ValueError(f"{out}: a rerun recording ends in .rrd")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    rec = rr.RecordingStream("millipcd", recording_id=out.stem)
    rec.save(str(tmp))
    logged = {}
    try:
        for path in map(Path, files):
            if not path.name.endswith((".h5", ".hdf5")):
                cloud = PointCloud.load(path)
                rec.log(f"world/{_stem(path)}", rr.Points3D(cloud.xyz), static=True)
                logged[f"world/{_stem(path)}"] = len(cloud)
                continue
            with Capture.open(path) as cap:
                logged.update(_log_capture(rr, rec, cap, frames, image, progress, FIELD_OF_VIEW_DEG,
                                           range_profile_dbfs))
    finally:
        rec.flush()
        rec.disconnect()
    tmp.replace(out)
    return logged


def _log_capture(rr, rec, cap, frames, image, progress, fov, range_profile_dbfs) -> dict:
    from millipcd.imaging.pipeline import _frame_range, image_capture

    idx = _frame_range(cap.num_frames, frames)
    T = np.asarray(cap.world_T_radar, dtype=np.float64)
    logged = {"world/radar": len(idx)}
    if cap.ground_truth is not None:
        rec.log("world/ground_truth", rr.Points3D(cap.ground_truth, colors=[150, 150, 150]), static=True)
        logged["world/ground_truth"] = len(cap.ground_truth)
    rec.log("world/trajectory", rr.LineStrips3D([T[:, :3, 3].astype(np.float32)], colors=[230, 40, 40]), static=True)
    rec.log("world/radar/fov", rr.LineStrips3D(_fov_lines(fov), colors=[255, 160, 0]), static=True)
    ranges = None
    coarse = None
    if image and len(idx):
        coarse = image_capture(cap, frames=frames, progress=progress)
        logged["world/coarse"] = len(coarse)
    for f in idx:
        rec.set_time("frame", sequence=int(f))
        rec.set_time("time", duration=float(cap.t[f]))
        rec.log("world/radar", rr.Transform3D(translation=T[f, :3, 3], mat3x3=T[f, :3, :3]))
        prof, ranges = range_profile_dbfs(cap.adc[f], cap.radar, channel_mean=True)
        rec.log("radar/range_profile", rr.BarChart(prof.astype(np.float32)))
        if coarse is not None:
            rec.log("world/coarse", rr.Points3D(coarse.xyz[coarse.frame == f]))
    if ranges is not None:
        rec.log("radar/range_bins_m", rr.AnyValues(range_m=ranges.astype(np.float32)), static=True)
    logged["radar/range_profile"] = len(idx)
    return logged
