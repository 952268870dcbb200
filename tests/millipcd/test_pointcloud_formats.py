"""PointCloud files by extension (PLY, PCD, NPZ, CSV) and Open3D conversion: every round trip keeps xyz and
each attribute with its dtype; an unknown extension is one line naming the file before any work."""

import numpy as np
import open3d as o3d
import pytest

from millipcd.cli.main import main
from millipcd.pointcloud import CLOUD_FORMATS, PointCloud, cloud_format

DTYPES = ("float32", "float64", "int32", "uint8", "int16", "uint16", "int8", "uint32")


def cloud(n=50, seed=0) -> PointCloud:
    rng = np.random.default_rng(seed)
    attrs = {f"a_{t}": (rng.normal(size=n) * 100).astype(t) for t in DTYPES}
    attrs["intensity"] = rng.random(n).astype(np.float32)
    return PointCloud(rng.normal(size=(n, 3)) * 3, attrs)


@pytest.mark.parametrize("ext", CLOUD_FORMATS)
def test_every_format_round_trips_xyz_and_attributes_with_their_dtypes(tmp_path, ext):
    c = cloud()
    path = c.save(tmp_path / f"c{ext}", comment="points in the radar frame")
    back = PointCloud.load(path)
    np.testing.assert_array_equal(back.xyz, c.xyz)
    assert sorted(back.attributes) == sorted(c.attributes)
    for k, v in c.attributes.items():
        assert back.attributes[k].dtype == v.dtype, k
        np.testing.assert_array_equal(back.attributes[k], v)
    assert not list(tmp_path.glob(".*tmp*"))   # written under a temporary name, then renamed


def test_ply_stores_64_bit_integers_as_float32_and_keeps_the_comment(tmp_path):
    path = PointCloud(np.ones((2, 3)), {"n": np.array([1, 2], np.int64)}).save(tmp_path / "c.ply", comment="TI's frame")
    assert b"comment TI's frame\n" in path.read_bytes()[:200]
    back = PointCloud.load(path)
    assert back.attributes["n"].dtype == np.float32 and back.attributes["n"].tolist() == [1.0, 2.0]


def test_empty_cloud_round_trips(tmp_path):
    for ext in (".ply", ".npz", ".csv"):
        back = PointCloud.load(PointCloud(np.zeros((0, 3)), {"v": np.zeros(0, np.float32)}).save(tmp_path / f"e{ext}"))
        assert back.xyz.shape == (0, 3) and back.attributes["v"].shape == (0,)


def test_open3d_tensor_cloud_round_trip_and_legacy_cloud():
    c = cloud()
    t = c.to_open3d()
    assert isinstance(t, o3d.t.geometry.PointCloud)
    np.testing.assert_array_equal(t.point.positions.numpy(), c.xyz)
    assert t.point["a_int32"].numpy().shape == (len(c), 1)
    back = PointCloud.from_open3d(t)
    np.testing.assert_array_equal(back.xyz, c.xyz)
    for k, v in c.attributes.items():
        np.testing.assert_array_equal(back.attributes[k], v)
        assert back.attributes[k].dtype == v.dtype
    legacy = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(c.xyz.astype(np.float64)))
    legacy.colors = o3d.utility.Vector3dVector(np.tile([[1.0, 0.5, 0.0]], (len(c), 1)))
    back = PointCloud.from_open3d(legacy)
    np.testing.assert_allclose(back.xyz, c.xyz)
    assert back.attributes["green"].tolist() == [0.5] * len(c)


def test_unknown_extension_and_bad_files_are_one_line_errors(tmp_path, capsys):
    with pytest.raises(ValueError, match=r"c\.xyz: unknown point cloud extension '\.xyz' \(expected \.ply, \.pcd"):
        cloud_format(tmp_path / "c.xyz")
    assert main(["image", str(tmp_path / "none.capture.h5"), "-o", str(tmp_path / "out.las")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "out.las: unknown point cloud extension '.las'" in err
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="bad.npz: not an NPZ file"):
        PointCloud.load(tmp_path / "bad.npz")
    (tmp_path / "bad.csv").write_text("a,b,c\n1,2,3\n")
    with pytest.raises(ValueError, match="bad.csv: a CSV point cloud needs a header row starting x,y,z"):
        PointCloud.load(tmp_path / "bad.csv")


@pytest.mark.parametrize("ext", [".pcd", ".npz", ".csv"])
def test_view_reads_every_cloud_format(tmp_path, ext, capsys):
    path = cloud(200).save(tmp_path / f"room{ext}")
    assert main(["view", str(path), "-o", str(tmp_path / "v.png")]) == 0
    assert "room (200 points)" in capsys.readouterr().out
