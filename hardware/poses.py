"""Phone poses -> ``world_T_radar`` at each radar frame (MilliPCD Section 5.1: clock offset, then splines).

Frames (docs/ARCHITECTURE.md: world z up; radar +x boresight, +y left, +z up):

* TUM files (RTAB-Map "Export poses", ``t x y z qx qy qz qw``): the world is already z up (RTAB-Map and
  ROS use x forward, y left, z up) and the pose is of the phone's body frame in that convention, so it is
  used as is.
* ARCore-style CSV: ARCore's world is y up (x right, z towards the viewer) and its camera pose is the
  OpenGL camera (x right, y up, looking along -z). ``ARCORE_WORLD_TO_WORLD`` turns the world z up and
  ``ARCORE_CAMERA_TO_BODY`` turns the camera into the body convention (x along the view, y left, z up).

``phone_T_radar`` (the extrinsic: the radar's pose in the phone body frame, rotation + lever arm [m]) then
gives ``world_T_radar = world_T_phone @ phone_T_radar``. The identity means the radar's boresight is the
camera's view direction and the two share an origin.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from millipcd.errors import read_text

# ARCore world (x right, y up, z towards the viewer) -> ours (z up): x' = x, y' = -z, z' = y.
ARCORE_WORLD_TO_WORLD = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
# OpenGL camera axes in the body frame (x forward, y left, z up): x_cam = right = -y, y_cam = up = z,
# z_cam = backward = -x. Columns are the camera axes.
ARCORE_CAMERA_TO_BODY = np.array([[0.0, 0, -1], [-1, 0, 0], [0, 1, 0]])


@dataclass
class PoseTrack:
    """Timed rigid poses of the phone's body frame.

    Attributes:
        t: float64 [P] strictly increasing times on the phone's clock [s].
        world_T_phone: float64 [P, 4, 4] poses in the world frame (z up) [m].
        source: file they came from.
    """

    t: np.ndarray
    world_T_phone: np.ndarray
    source: str = ""


def make_pose(R, p) -> np.ndarray:
    """float64 [..., 4, 4] from rotation matrices [..., 3, 3] and translations [..., 3] [m]."""
    R, p = np.asarray(R, float), np.asarray(p, float)
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3], T[..., :3, 3], T[..., 3, 3] = R, p, 1.0
    return T


def _check_times(t: np.ndarray, path) -> None:
    if len(t) < 4:
        raise ValueError(f"{path}: {len(t)} poses; at least 4 are needed to interpolate")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        raise ValueError(f"{path}: timestamps not strictly increasing at pose {bad[0] + 1} "
                         f"({float(t[bad[0] + 1])!r} s after {float(t[bad[0]])!r} s)")


def _rotations(q: np.ndarray, path) -> Rotation:
    norms = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(~np.isfinite(norms) | (np.abs(norms - 1) > 1e-2))
    if bad.size:
        raise ValueError(f"{path}: pose {bad[0] + 1} has a quaternion of norm {norms[bad[0]]:.4f}, not 1")
    return Rotation.from_quat(q)  # scalar last: qx qy qz qw


def read_tum(path) -> PoseTrack:
    """RTAB-Map / TUM trajectory: lines ``t x y z qx qy qz qw`` (``#`` comments), optionally followed by a
    node id (RTAB-Map's "RGBD-SLAM + ID" export); t [s], x y z [m]."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such pose file")
    rows = []
    for n, line in enumerate(read_text(path, "pose file").splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.replace(",", " ").split()
        try:
            vals = [float(v) for v in parts]
        except ValueError:
            raise ValueError(f"{path}:{n}: not numbers: {s[:60]!r}") from None
        if len(vals) not in (8, 9):  # RTAB-Map's "RGBD-SLAM + ID" export appends the node id
            raise ValueError(f"{path}:{n}: expected 8 values 't x y z qx qy qz qw' (+ id), got {len(vals)}")
        rows.append(vals[:8])
    a = np.array(rows, dtype=np.float64).reshape(-1, 8)
    _check_times(a[:, 0], path)
    R = _rotations(a[:, 4:8], path).as_matrix()
    return PoseTrack(a[:, 0], make_pose(R, a[:, 1:4]), str(path))


_CSV_COLUMNS = {"t": ("timestamp", "timestamp_s", "timestamp_ns", "time", "t"),
                "x": ("tx", "px", "x"), "y": ("ty", "py", "y"), "z": ("tz", "pz", "z"),
                "qx": ("qx",), "qy": ("qy",), "qz": ("qz",), "qw": ("qw",)}


def read_arcore_csv(path) -> PoseTrack:
    """ARCore-style CSV with a header naming ``timestamp`` (s, or ns if the column is ``timestamp_ns``
    or the values exceed 1e12), ``tx ty tz`` (or ``x y z``) [m] and ``qx qy qz qw``: the camera pose
    (``Camera.getPose()``) in ARCore's world. Converted to the z-up world and the body frame."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such pose file")
    with io.StringIO(read_text(path, "pose file"), newline="") as f:
        reader = csv.reader(f)
        try:
            header = [h.strip().lower() for h in next(reader)]
        except StopIteration:
            raise ValueError(f"{path}: empty pose file") from None
        cols = {}
        for key, names in _CSV_COLUMNS.items():
            hit = [header.index(nm) for nm in names if nm in header]
            if not hit:
                raise ValueError(f"{path}: header has no {key} column (one of {', '.join(names)}); got {header}")
            cols[key] = hit[0]
        rows = []
        for n, row in enumerate(reader, start=2):
            if not row or not "".join(row).strip():
                continue
            try:
                rows.append([float(row[cols[k]]) for k in _CSV_COLUMNS])
            except (ValueError, IndexError):
                raise ValueError(f"{path}:{n}: bad row {','.join(row)[:60]!r}") from None
    a = np.array(rows, dtype=np.float64).reshape(-1, 8)
    t = a[:, 0]
    if header[cols["t"]].endswith("_ns") or (len(t) and np.abs(t).max() > 1e12):
        t = t / 1e9
    _check_times(t, path)
    R_cam = _rotations(a[:, 4:8], path).as_matrix()
    R = ARCORE_WORLD_TO_WORLD @ R_cam @ ARCORE_CAMERA_TO_BODY.T
    p = a[:, 1:4] @ ARCORE_WORLD_TO_WORLD.T
    return PoseTrack(t, make_pose(R, p), str(path))


def read_poses(path, fmt: str = "auto") -> PoseTrack:
    """``fmt``: "tum", "arcore" or "auto" (a CSV whose first line has letters is ARCore-style)."""
    path = Path(path)
    if fmt == "auto":
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such pose file")
        first = next((ln for ln in read_text(path, "pose file").splitlines() if ln.strip() and not ln.startswith("#")),
                     "")
        fmt = "arcore" if any(c.isalpha() and c not in "eE" for c in first) else "tum"
    if fmt == "tum":
        return read_tum(path)
    if fmt == "arcore":
        return read_arcore_csv(path)
    raise ValueError(f"unknown pose format {fmt!r} (tum, arcore, auto)")


def write_tum(path, t, world_T) -> None:
    """Write poses as TUM lines (tests and tools)."""
    q = Rotation.from_matrix(np.asarray(world_T)[:, :3, :3]).as_quat()
    p = np.asarray(world_T)[:, :3, 3]
    np.savetxt(path, np.column_stack([t, p, q]), fmt="%.9f", header="t x y z qx qy qz qw")


def load_extrinsic(spec) -> np.ndarray:
    """phone_T_radar float64 [4, 4] from None (identity), a 4x4 array, or a dict / JSON file / JSON string:
    ``{"phone_T_radar": 4x4}`` or ``{"rotation_deg": [rx, ry, rz] (xyz Euler), "translation": [x, y, z] [m]}``."""
    if spec is None:
        return np.eye(4)
    if not isinstance(spec, (str, Path, dict)):
        T = np.asarray(spec, dtype=np.float64)
    else:
        d = spec
        if not isinstance(spec, dict):
            text = read_text(spec, "extrinsic JSON file") if Path(spec).is_file() else str(spec)
            try:
                d = json.loads(text)
            except json.JSONDecodeError:
                raise ValueError(f"{spec}: extrinsic is neither a JSON file nor a JSON string") from None
        if not isinstance(d, dict):
            raise ValueError(f"{spec}: extrinsic JSON must be an object")
        if "phone_T_radar" in d:
            T = np.asarray(d["phone_T_radar"], dtype=np.float64)
        else:
            R = Rotation.from_euler("xyz", d.get("rotation_deg", [0, 0, 0]), degrees=True).as_matrix()
            T = make_pose(R, d.get("translation", [0, 0, 0]))
    from millipcd.capture import check_pose

    return check_pose(T, "extrinsic phone_T_radar")


@dataclass
class SyncResult:
    """Radar frames matched to poses.

    Attributes:
        keep: bool [F] frames inside the pose time range (others dropped).
        world_T_radar: float64 [K, 4, 4] poses of the kept frames (K = keep.sum()).
        clock_offset: radar time = phone time + clock_offset [s].
        dropped_before, dropped_after: frames dropped at each end.
    """

    keep: np.ndarray
    world_T_radar: np.ndarray
    clock_offset: float
    dropped_before: int
    dropped_after: int


def interpolate(track: PoseTrack, t_query) -> np.ndarray:
    """world_T_phone at phone-clock times ``t_query`` [Q] (inside the track's range): float64 [Q, 4, 4].

    Position: cubic spline per axis; rotation: scipy's RotationSpline (C2, on SO(3))."""
    tq = np.asarray(t_query, dtype=np.float64)
    pos = CubicSpline(track.t, track.world_T_phone[:, :3, 3], axis=0)(tq)
    rot = RotationSpline(track.t, Rotation.from_matrix(track.world_T_phone[:, :3, :3]))(tq)
    return make_pose(rot.as_matrix(), pos)


def synchronise(track: PoseTrack, t_radar, phone_T_radar=None, clock_offset: float | None = None) -> SyncResult:
    """Poses of the radar at its frame times ``t_radar`` [F] (radar clock, s).

    ``clock_offset`` (radar time = phone time + offset) defaults to aligning the first pose with the first
    radar frame, i.e. both recordings started together; pass it when a sync event gives a better value.
    """
    t_radar = np.asarray(t_radar, dtype=np.float64)
    if clock_offset is None:
        clock_offset = float(t_radar[0] - track.t[0])
    t_phone = t_radar - clock_offset
    eps = 1e-9
    keep = (t_phone >= track.t[0] - eps) & (t_phone <= track.t[-1] + eps)
    before = int(np.sum(t_phone < track.t[0] - eps))
    after = int(np.sum(t_phone > track.t[-1] + eps))
    T = interpolate(track, np.clip(t_phone[keep], track.t[0], track.t[-1]))
    return SyncResult(keep, T @ load_extrinsic(phone_T_radar), clock_offset, before, after)
