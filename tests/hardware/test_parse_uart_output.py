"""``hw parse-uart -o``: the juhasch recording's points written as a cloud, in the radar frame by default or in
TI's (``--ti-frame``), the frame named in the output and the file, and ``view`` reading the file."""

import json

import numpy as np
import pytest

from hardware.tlv import radar_to_ti_frame, ti_to_radar_frame
from millipcd.cli.main import main
from millipcd.pointcloud import PointCloud

DUMP = "raw_radar_data_20250808_162518.bin"
TI_FIRST = (0.1572, 0.2130)   # the recording's README: record 1's first point (x, y) in TI's frame


def test_frames_are_inverse():
    p = np.random.default_rng(0).normal(size=(10, 3))
    np.testing.assert_array_equal(radar_to_ti_frame(ti_to_radar_frame(p)), p)
    np.testing.assert_array_equal(radar_to_ti_frame([[2.0, 0.0, 0.5]]), [[0.0, 2.0, 0.5]])   # boresight: TI's +y


@pytest.mark.parametrize("ext", [".ply", ".csv"])
def test_parse_uart_writes_points_in_the_frame_asked_for(uart_dir, tmp_path, capsys, ext):
    dump = str(uart_dir / DUMP)
    out_ti, out_radar = tmp_path / f"ti{ext}", tmp_path / f"radar{ext}"
    assert main(["hw", "parse-uart", dump, "--ti-frame", "-o", str(out_ti)]) == 0
    line = capsys.readouterr().out.strip()
    assert line == f"{out_ti}: 547 points of 56 frames, in TI's frame (x right, y forward/boresight, z up) [m]"
    assert main(["hw", "parse-uart", dump, "-o", str(out_radar)]) == 0
    assert "in the radar frame (x forward/boresight, y left, z up)" in capsys.readouterr().out
    ti, radar = PointCloud.load(out_ti), PointCloud.load(out_radar)
    np.testing.assert_allclose(ti.xyz[0, :2], TI_FIRST, atol=1e-4)
    np.testing.assert_allclose(radar.xyz[0, :2], (TI_FIRST[1], -TI_FIRST[0]), atol=1e-4)
    np.testing.assert_array_equal(radar_to_ti_frame(radar.xyz), ti.xyz)
    assert ti.attributes["frame"][0] == 1 and sorted(set(ti.attributes["frame"].tolist())) == list(range(1, 56, 2))
    assert ti.attributes["frame"].dtype == np.int32 and len(ti.attributes["velocity"]) == 547
    assert "TI's frame (x right" in out_ti.read_bytes()[:400].decode("ascii", "replace")
    assert main(["view", str(out_ti), "-o", str(tmp_path / "v.png")]) == 0
    assert "ti (547 points)" in capsys.readouterr().out


def test_parse_uart_lists_and_dumps_json_in_ti_frame(uart_dir, capsys):
    assert main(["hw", "parse-uart", str(uart_dir / DUMP), "--ti-frame"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[1].split()[:4] == ["x", f"{TI_FIRST[0]:.3f}", "y", f"{TI_FIRST[1]:.3f}"]
    assert out[-1].endswith("points in TI's frame (x right, y forward/boresight, z up) [m]")
    assert main(["hw", "parse-uart", str(uart_dir / DUMP), "--json", "--ti-frame"]) == 0
    lines = [json.loads(ln) for ln in capsys.readouterr().out.splitlines()]
    np.testing.assert_allclose(lines[0]["points"][0][:2], TI_FIRST, atol=1e-4)
    assert lines[-1]["points_frame"].startswith("TI's frame")


def test_parse_uart_refuses_an_unknown_extension_before_parsing(uart_dir, tmp_path, capsys):
    assert main(["hw", "parse-uart", str(uart_dir / DUMP), "-o", str(tmp_path / "p.txt")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "p.txt: unknown point cloud extension '.txt'" in err
    assert not (tmp_path / "p.txt").exists()
