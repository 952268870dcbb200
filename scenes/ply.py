"""Binary little-endian PLY, written byte-for-byte deterministically (no timestamps or comments), which
Mitsuba's ``ply`` shape and trimesh both read: meshes and ground-truth point clouds of scene folders."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_ply(path, vertices: np.ndarray, faces: np.ndarray | None = None, normals: np.ndarray | None = None) -> None:
    """Binary PLY: ``vertices`` float32 [V, 3] [m], optional ``normals`` float32 [V, 3], optional triangle
    ``faces`` int [F, 3] (stored as ``list uchar int vertex_indices``)."""
    v = np.asarray(vertices, "<f4").reshape(-1, 3)
    cols = [v]
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(v)}",
              "property float x", "property float y", "property float z"]
    if normals is not None:
        cols.append(np.asarray(normals, "<f4").reshape(-1, 3))
        header += ["property float nx", "property float ny", "property float nz"]
    if faces is not None:
        header += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    header.append("end_header")
    with open(path, "wb") as f:
        f.write(("\n".join(header) + "\n").encode("ascii"))
        f.write(np.ascontiguousarray(np.concatenate(cols, axis=1), "<f4").tobytes())
        if faces is not None:
            rec = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", (3,))])
            rec["n"], rec["i"] = 3, np.asarray(faces)
            f.write(rec.tobytes())


def read_point_ply(path) -> tuple[np.ndarray, np.ndarray]:
    """(points float32 [M, 3], normals float32 [M, 3]) from a binary PLY written by :func:`write_ply`."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing")
    data = path.read_bytes()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise ValueError(f"{path}: not a PLY file")
    lines = data[:end].decode("ascii", "replace").splitlines()
    if "format binary_little_endian 1.0" not in lines:
        raise ValueError(f"{path}: expected binary_little_endian PLY")
    props = [ln.split()[-1] for ln in lines if ln.startswith("property float")]
    counts = [int(ln.split()[-1]) for ln in lines if ln.startswith("element vertex")]
    if props[:6] != ["x", "y", "z", "nx", "ny", "nz"] or len(counts) != 1:
        raise ValueError(f"{path}: expected float x y z nx ny nz vertex properties, got {props}")
    n, width = counts[0], len(props)
    body = data[end + len(b"end_header\n"):]
    if len(body) < n * width * 4:
        raise ValueError(f"{path}: truncated ({len(body)} bytes for {n} points)")
    a = np.frombuffer(body, "<f4", count=n * width).reshape(n, width)
    return a[:, :3].astype(np.float32), a[:, 3:6].astype(np.float32)
