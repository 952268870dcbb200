"""Point clouds with per-point attributes, and their files: PLY, PCD, NPZ and CSV, chosen by extension.

A ``PointCloud`` is what imaging produces and what the CLI writes: ``xyz float32 [N, 3]`` [m] plus named
per-point attributes (``intensity float32 [N]``, ``frame int32 [N]``, ...). Every format keeps xyz and every
attribute with its dtype (PLY, which has no 64-bit integers or bools, stores those as float32): PLY
(binary little-endian, vertex-only, by :mod:`millipcd.ply`), PCD (Open3D's binary
compressed writer), NPZ (one array per name: ``xyz`` and each attribute) and CSV (a header row of names
and a ``# dtypes:`` comment, so that every column comes back with its dtype).
:meth:`PointCloud.to_open3d` and :meth:`PointCloud.from_open3d` convert to and from Open3D's tensor
point cloud (attributes as ``[N, 1]`` tensors) and read its legacy one (points, colours, normals).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from millipcd.ply import read_ply, write_ply


@dataclass
class PointCloud:
    """xyz float32 [N, 3] in metres, and per-point attributes (each an array [N])."""

    xyz: np.ndarray
    attributes: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        self.xyz = np.asarray(self.xyz, dtype=np.float32).reshape(-1, 3)
        for k, v in list(self.attributes.items()):
            v = np.asarray(v)
            if v.shape != (len(self.xyz),):
                raise ValueError(f"attribute {k!r} has shape {v.shape}, expected ({len(self.xyz)},)")
            self.attributes[k] = v

    def __len__(self):
        return len(self.xyz)

    @property
    def intensity(self) -> np.ndarray:
        return self.attributes.get("intensity", np.ones(len(self), np.float32))

    @property
    def frame(self) -> np.ndarray:
        return self.attributes.get("frame", np.full(len(self), -1, np.int32))

    def select(self, mask) -> "PointCloud":
        return PointCloud(self.xyz[mask], {k: v[mask] for k, v in self.attributes.items()})

    @staticmethod
    def concatenate(clouds: list["PointCloud"]) -> "PointCloud":
        if not clouds:
            return PointCloud(np.zeros((0, 3), np.float32))
        keys = set(clouds[0].attributes)
        return PointCloud(np.concatenate([c.xyz for c in clouds]),
                          {k: np.concatenate([c.attributes[k] for c in clouds]) for k in keys})

    def save(self, path, comment: str | None = None) -> Path:
        """Write to ``path`` in the format of its extension (``CLOUD_FORMATS``); ``comment``: one line kept in
        the file where the format has room for it (PLY comment, CSV ``#`` line, NPZ ``comment``), e.g. the
        points' frame of reference. Written under a temporary name first, so a failure leaves no half file."""
        fmt = cloud_format(path)
        path = Path(path)
        if fmt == ".ply":
            return write_ply(path, self.xyz, comment=comment, **self.attributes)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.tmp{fmt}")   # Open3D picks its writer by the extension
        if fmt == ".pcd":
            import open3d as o3d

            if not o3d.t.io.write_point_cloud(str(tmp), self.to_open3d(), write_ascii=False, compressed=True):
                raise OSError(f"{path}: Open3D could not write this PCD file")
        elif fmt == ".npz":
            extra = {"comment": np.array(comment)} if comment else {}
            with open(tmp, "wb") as f:
                np.savez_compressed(f, xyz=self.xyz, **self.attributes, **extra)
        else:
            _write_csv(tmp, self, comment)
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path) -> "PointCloud":
        """Read a cloud written by :meth:`save` (or any PLY/PCD file), by the extension of ``path``."""
        fmt = cloud_format(path)
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such file")
        if fmt == ".ply":
            return cls(*read_ply(path))
        if fmt == ".pcd":
            import open3d as o3d

            cloud = o3d.t.io.read_point_cloud(str(path))
            if "positions" not in cloud.point:
                raise ValueError(f"{path}: not a PCD point cloud (no x y z fields)")
            return cls.from_open3d(cloud)
        if fmt == ".npz":
            import zipfile

            try:
                with np.load(path, allow_pickle=False) as z:
                    arrays = {k: z[k] for k in z.files}
            except (zipfile.BadZipFile, OSError, ValueError, EOFError) as e:
                raise ValueError(f"{path}: not an NPZ file of arrays ({type(e).__name__}: {e})") from None
            if "xyz" not in arrays:
                raise ValueError(f"{path}: an NPZ point cloud needs an 'xyz' array (has {sorted(arrays)})")
            return cls(arrays.pop("xyz"), {k: v for k, v in arrays.items() if k != "comment"})
        return _read_csv(path)

    def to_open3d(self):
        """Open3D tensor point cloud (``open3d.t.geometry.PointCloud``): positions float32 [N, 3] [m] and each
        attribute as a ``[N, 1]`` tensor of its dtype (``colors``/``normals`` keep Open3D's meaning)."""
        import open3d as o3d

        cloud = o3d.t.geometry.PointCloud(o3d.core.Tensor(self.xyz))
        for k, v in self.attributes.items():
            cloud.point[k] = o3d.core.Tensor(np.ascontiguousarray(v.reshape(len(v), *v.shape[1:], 1)))
        return cloud

    @classmethod
    def from_open3d(cls, cloud) -> PointCloud:
        """From an Open3D tensor point cloud (every ``[N]``/``[N, 1]`` attribute kept) or a legacy
        ``open3d.geometry.PointCloud`` (points; colours and normals as ``red green blue``/``nx ny nz``)."""
        import open3d as o3d

        if isinstance(cloud, o3d.geometry.PointCloud):
            attrs = {}
            for name, cols in (("colors", ("red", "green", "blue")), ("normals", ("nx", "ny", "nz"))):
                a = np.asarray(getattr(cloud, name))
                if len(a):
                    attrs.update({c: a[:, i].astype(np.float32) for i, c in enumerate(cols)})
            return cls(np.asarray(cloud.points), attrs)
        xyz = cloud.point["positions"].numpy()
        attrs = {}
        for k in cloud.point:
            v = cloud.point[k].numpy()
            if k != "positions" and v.ndim == 2 and v.shape[1] == 1:
                attrs[k] = v[:, 0]
            elif k != "positions":   # [N, 3] colours or normals: one column each
                attrs.update({f"{k}_{i}": v[:, i] for i in range(v.shape[1])})
        return cls(xyz, attrs)


CLOUD_FORMATS = (".ply", ".pcd", ".npz", ".csv")
"""Point cloud file extensions :meth:`PointCloud.save` and :meth:`PointCloud.load` know."""


def voxel_first(xyz, voxel: float) -> np.ndarray:
    """int [M]: ascending indices of the first point of ``xyz`` float [N, 3] [m] in each ``voxel`` [m] cube."""
    if not voxel > 0:
        raise ValueError(f"voxel_first: voxel must be > 0 m, got {voxel}")
    xyz = np.asarray(xyz).reshape(-1, 3)
    _, first = np.unique(np.floor(xyz / voxel).astype(np.int64), axis=0, return_index=True)
    return np.sort(first)


def cloud_format(path) -> str:
    """The extension of ``path`` among ``CLOUD_FORMATS`` (lower case), else a ValueError naming the file and
    the accepted ones. Commands call it on ``-o`` before any work, so a typo costs nothing."""
    ext = Path(path).suffix.lower()
    if ext not in CLOUD_FORMATS:
        raise ValueError(f"{path}: unknown point cloud extension {ext or '(none)'!r} "
                         f"(expected {', '.join(CLOUD_FORMATS)})")
    return ext


def _write_csv(path: Path, cloud: PointCloud, comment: str | None) -> None:
    """Comment lines (``comment``; ``# dtypes: ...``, one per column), a header row of names, one row a point:
    float32 with 9 significant digits and float64 with 17 (both exact), integers as integers."""
    cols = {"x": cloud.xyz[:, 0], "y": cloud.xyz[:, 1], "z": cloud.xyz[:, 2], **cloud.attributes}
    if any("," in name for name in cols):
        raise ValueError(f"{path}: attribute names may not contain a comma in a CSV file ({list(cols)})")
    fmts = ["%d" if c.dtype.kind in "iub" else ("%.9g" if c.dtype.itemsize <= 4 else "%.17g") for c in cols.values()]
    table = np.empty((len(cloud), len(cols)), dtype=object)
    for i, c in enumerate(cols.values()):
        table[:, i] = c
    header = [f"# {' '.join(comment.split())}"] if comment else []
    header += ["# dtypes: " + ",".join(c.dtype.name for c in cols.values()), ",".join(cols)]
    np.savetxt(path, table, fmt=fmts, delimiter=",", header="\n".join(header), comments="")


def _read_csv(path: Path) -> PointCloud:
    """A CSV of :func:`_write_csv` (or any with a header row x,y,z,...: columns float64 without dtypes)."""
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    dtypes = [line.split(":", 1)[1].strip().split(",") for line in lines if line.startswith("# dtypes:")]
    rows = [i for i, line in enumerate(lines) if line.strip() and not line.startswith("#")]
    names = lines[rows[0]].split(",") if rows else []
    if names[:3] != ["x", "y", "z"]:
        raise ValueError(f"{path}: a CSV point cloud needs a header row starting x,y,z "
                         f"(got {lines[rows[0]][:60] if rows else 'none'!r})")
    types = dtypes[0] if dtypes and len(dtypes[0]) == len(names) else ["float64"] * len(names)
    data = (np.loadtxt(path, delimiter=",", comments="#", skiprows=rows[0] + 1, ndmin=2, dtype=str)
            if len(rows) > 1 else np.zeros((0, len(names)), str)).reshape(-1, len(names))
    cols = {n: data[:, i].astype(t) for i, (n, t) in enumerate(zip(names, types))}
    return PointCloud(np.stack([cols.pop("x"), cols.pop("y"), cols.pop("z")], axis=1), cols)
