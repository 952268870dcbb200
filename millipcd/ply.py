"""PLY files, the project's one reader and writer (numpy only, so that ``scenes`` and ``hardware`` use it too).

Written: binary little-endian, vertices ``x y z`` float32 [m] and any per-vertex attributes with their
dtype (PLY has no 64-bit integers or bools: those become float32), optionally triangles (``element face``,
``list uchar int vertex_indices``) and comment lines. Nothing else goes into the header (no timestamps), so
the same arguments give the same bytes: scene folders are bit-for-bit deterministic, and Mitsuba's ``ply``
shape, trimesh and Open3D read the files. Read: the vertices of such a file directly; anything else (ASCII,
big-endian, faces before vertices) through trimesh.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

_PLY_TYPES = {"float32": "float", "float64": "double", "int32": "int", "uint32": "uint", "int16": "short",
              "uint16": "ushort", "int8": "char", "uint8": "uchar"}
_NP_TYPES = {"float": "f4", "float32": "f4", "double": "f8", "float64": "f8", "int": "i4", "int32": "i4",
             "uint": "u4", "uint32": "u4", "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
             "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1"}
_END = b"end_header\n"


def write_ply(path, xyz, comment: str | None = None, faces=None, **attributes) -> Path:
    """Write ``xyz [N, 3]`` [m] (stored float32) with per-vertex ``attributes`` (each [N]; e.g. ``nx``, ``ny``,
    ``nz`` for normals), optional triangles ``faces int [F, 3]`` and an optional ``comment`` line. Written
    under a temporary name first, so a failure never leaves a half-written file under ``path``."""
    path = Path(path)
    xyz = np.asarray(xyz, dtype=np.float32).reshape(-1, 3)
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    cols = {}
    for name, v in attributes.items():
        v = np.asarray(v).reshape(-1)
        if v.dtype.name not in _PLY_TYPES:
            v = v.astype(np.float32)
        if len(v) != len(xyz):
            raise ValueError(f"{path}: attribute {name!r} has {len(v)} values for {len(xyz)} vertices")
        fields.append((name, v.dtype.newbyteorder("<").str))
        cols[name] = v
    data = np.empty(len(xyz), dtype=fields)
    data["x"], data["y"], data["z"] = xyz.T
    for name, v in cols.items():
        data[name] = v
    header = ["ply", "format binary_little_endian 1.0"]
    header += [f"comment {' '.join(comment.split())}"] if comment else []
    header.append(f"element vertex {len(xyz)}")
    header += [f"property {_PLY_TYPES[np.dtype(t).name]} {n}" for n, t in fields]
    if faces is not None:
        faces = np.asarray(faces).reshape(-1, 3)
        header += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    header.append("end_header")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(("\n".join(header) + "\n").encode("ascii"))
        f.write(data.tobytes())
        if faces is not None:
            rec = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", (3,))])
            rec["n"], rec["i"] = 3, faces
            f.write(rec.tobytes())
    tmp.replace(path)
    return path


def read_ply(path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(xyz float32 [N, 3], {attribute: [N]}) of the vertices of a PLY file (see module).

    FileNotFoundError for a missing file, ValueError (naming the file) for one that is not PLY or is cut short.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    with open(path, "rb") as f:
        head = f.read(4096)
    end = head.find(_END)
    if not head.startswith(b"ply") or end < 0:
        raise ValueError(f"{path}: not a PLY file")
    lines = head[:end].decode("ascii", "replace").splitlines()
    elements = [line for line in lines if line.startswith("element ")]
    if "format binary_little_endian 1.0" in lines and elements and elements[0].split()[1] == "vertex":
        n = int(elements[0].split()[2])
        props, started = [], False
        for line in lines:
            if line.startswith("element "):
                if started:
                    break
                started = line.split()[1] == "vertex"
            elif started and line.startswith("property ") and "list" not in line:
                _, t, name = line.split()
                props.append((name, "<" + _NP_TYPES[t]))
        data = np.fromfile(path, dtype=props, count=n, offset=end + len(_END))
        if len(data) != n:
            raise ValueError(f"{path}: truncated ({len(data)} of {n} vertices)")
        xyz = np.stack([data["x"], data["y"], data["z"]], axis=1).astype(np.float32)
        return xyz, {k: data[k] for k, _ in props if k not in ("x", "y", "z")}
    import trimesh

    geom = trimesh.load(path, process=False)
    return np.asarray(geom.vertices, dtype=np.float32), {}
