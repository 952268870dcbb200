import json
import subprocess
import sys

import h5py
import numpy as np
import pytest

from millipcd.capture import Capture, CaptureError, CaptureWriter
from millipcd.radar import IWR6843ISK

RADAR = IWR6843ISK.replace(num_loops=2, num_samples=64, sample_rate=1.8e6)


def frame(i):
    rng = np.random.default_rng(i)
    return (rng.standard_normal(RADAR.frame_shape) + 1j * rng.standard_normal(RADAR.frame_shape)).astype(np.complex64)


def pose(i):
    T = np.eye(4)
    c, s = np.cos(0.1 * i), np.sin(0.1 * i)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = [0.01 * i, 0.02 * i, 1.2]
    return T


def write(path, n=5, gt=True, **kw):
    with CaptureWriter(path, radar=RADAR, source="sim", provenance={"seed": 3}, **kw) as w:
        for i in range(n):
            w.append(frame(i), 0.05 * i, pose(i), extras={"num_paths": np.array([i, 2 * i], np.int32)})
        if gt:
            w.set_ground_truth(np.arange(30, dtype=np.float32).reshape(10, 3))
    return path


def test_round_trip(tmp_path):
    p = write(tmp_path / "a.capture.h5")
    with Capture.open(p) as cap:
        assert cap.num_frames == 5 and cap.source == "sim" and cap.radar == RADAR
        assert cap.adc.shape == (5,) + RADAR.frame_shape and cap.adc.dtype == np.complex64
        np.testing.assert_array_equal(cap.adc[3], frame(3))
        np.testing.assert_array_equal(cap.adc[1:3][1], frame(2))
        np.testing.assert_allclose(cap.t, 0.05 * np.arange(5))
        np.testing.assert_allclose(cap.world_T_radar[4], pose(4))
        assert cap.ground_truth.shape == (10, 3)
        np.testing.assert_array_equal(cap.extras()["num_paths"][:, 1], 2 * np.arange(5))
        assert cap.provenance == {"seed": 3}
        s = cap.summary()
        assert s["frames"] == 5 and s["ground_truth_points"] == 10
        assert cap.path_length == pytest.approx(4 * np.hypot(0.01, 0.02))


def test_adc_is_lazy(tmp_path):
    p = write(tmp_path / "a.capture.h5")
    with Capture.open(p) as cap:
        assert isinstance(cap.adc._ds, h5py.Dataset)   # nothing read until indexed
        with pytest.raises(IndexError):
            cap.adc[5]


_KILLED_WRITER = """
import os, sys, numpy as np
sys.path.insert(0, {root!r})
from tests.millipcd.test_capture import RADAR, frame, pose
from millipcd.capture import CaptureWriter
w = CaptureWriter({path!r}, radar=RADAR, source="sim")
for i in range(7):
    w.append(frame(i), 0.05 * i, pose(i))
h = w._h5
h["adc"].resize(8, axis=0)          # half of frame 7 is on disk when the process dies
h["adc"][7] = frame(7)
h.flush()
os._exit(9)
"""


def test_killed_writer_leaves_readable_file(tmp_path):
    p = tmp_path / "killed.capture.h5"
    root = str(__import__("pathlib").Path(__file__).resolve().parents[2])
    r = subprocess.run([sys.executable, "-c", _KILLED_WRITER.format(root=root, path=str(p))])
    assert r.returncode == 9
    with Capture.open(p) as cap:
        assert cap.num_frames == 7
        np.testing.assert_array_equal(cap.adc[6], frame(6))
    # and the writer resumes from there
    with CaptureWriter(p, radar=RADAR, source="sim", resume=True) as w:
        assert w.num_frames == 7
        w.append(frame(7), 0.35, pose(7))
    with Capture.open(p) as cap:
        assert cap.num_frames == 8
        np.testing.assert_array_equal(cap.adc[7], frame(7))


_KILLED_BLOCK_WRITER = """
import os, sys, numpy as np
sys.path.insert(0, {root!r})
from tests.millipcd.test_capture import RADAR, frame, pose
from millipcd.capture import CaptureWriter
w = CaptureWriter({path!r}, radar=RADAR, source="sim")
w.append_frames(np.stack([frame(i) for i in range(5)]), 0.05 * np.arange(5), np.stack([pose(i) for i in range(5)]))
h = w._h5
h["adc"].resize(9, axis=0)          # most of the next block is on disk when the process dies
h["adc"][5:9] = np.stack([frame(i) for i in range(5, 9)])
h.flush()
os._exit(9)
"""


def test_block_writes_equal_frame_writes_and_a_killed_block_is_ignored(tmp_path):
    a = write(tmp_path / "a.capture.h5", gt=False)
    b = tmp_path / "b.capture.h5"
    with CaptureWriter(b, radar=RADAR, source="sim", provenance={"seed": 3}) as w:
        w.append_frames(np.stack([frame(i) for i in range(2)]), [0.0, 0.05], np.stack([pose(0), pose(1)]),
                        extras={"num_paths": np.array([[0, 0], [1, 2]], np.int32)})
        w.append_frames(np.stack([frame(i) for i in range(2, 5)]), 0.05 * np.arange(2, 5),
                        np.stack([pose(i) for i in range(2, 5)]),
                        extras={"num_paths": np.array([[i, 2 * i] for i in range(2, 5)], np.int32)})
        # a bad frame anywhere in a block writes none of it
        with pytest.raises(ValueError, match="frame 6: adc has non-finite"):
            bad = np.stack([frame(5), frame(6)])
            bad[1, 0, 0, 0, 0] = np.nan
            w.append_frames(bad, [0.25, 0.3], np.stack([pose(5), pose(6)]),
                            extras={"num_paths": np.zeros((2, 2), np.int32)})
        assert w.num_frames == 5
    with Capture.open(a) as x, Capture.open(b) as y:
        np.testing.assert_array_equal(np.asarray(x.adc), np.asarray(y.adc))
        np.testing.assert_array_equal(x.t, y.t)
        np.testing.assert_array_equal(x.world_T_radar, y.world_T_radar)
        np.testing.assert_array_equal(x.extras()["num_paths"], y.extras()["num_paths"])
    p = tmp_path / "killed.capture.h5"
    root = str(__import__("pathlib").Path(__file__).resolve().parents[2])
    r = subprocess.run([sys.executable, "-c", _KILLED_BLOCK_WRITER.format(root=root, path=str(p))])
    assert r.returncode == 9
    with Capture.open(p) as cap:
        assert cap.num_frames == 5
        np.testing.assert_array_equal(cap.adc[4], frame(4))


def test_resume_with_other_config_fails(tmp_path):
    p = write(tmp_path / "a.capture.h5")
    with pytest.raises(CaptureError, match="radar configuration differs"):
        CaptureWriter(p, radar=RADAR.replace(num_loops=1), source="sim", resume=True)
    with pytest.raises(FileExistsError, match="a.capture.h5"):
        CaptureWriter(p, radar=RADAR, source="sim")


def _edit(path, fn):
    with h5py.File(path, "r+") as h:
        fn(h)
    return path


@pytest.mark.parametrize("edit, message", [
    (lambda h: h.attrs.__setitem__("format_version", 2), "format_version 2 is not supported"),
    (lambda h: h.attrs.__delitem__("radar"), "missing 'radar'"),
    (lambda h: h.attrs.__setitem__("radar", json.dumps({**RADAR.to_dict(), "num_loops": 3})), "adc has shape"),
    (lambda h: h["t"].__setitem__(3, 0.0), "not strictly increasing"),
    (lambda h: h["t"].__setitem__(2, np.nan), "non-finite"),
    (lambda h: h["world_T_radar"].__setitem__(2, np.full((4, 4), np.nan)), "world_T_radar has non-finite"),
    (lambda h: h["world_T_radar"].__setitem__(1, np.diag([2.0, 1, 1, 1])), "not rigid"),
    (lambda h: h["world_T_radar"].__setitem__(1, np.diag([-1.0, 1, 1, 1])), "not rigid"),
    (lambda h: h.__delitem__("t"), "missing dataset 't'"),
])
def test_validation_errors_name_file_and_problem(tmp_path, edit, message):
    p = _edit(write(tmp_path / "bad.capture.h5"), edit)
    with pytest.raises(CaptureError, match=message) as e:
        Capture.open(p)
    assert str(e.value).startswith(str(p))
    assert "\n" not in str(e.value)


def test_not_hdf5_and_missing(tmp_path):
    junk = tmp_path / "junk.capture.h5"
    junk.write_bytes(b"not hdf5 at all")
    with pytest.raises(CaptureError, match="junk.capture.h5: not a readable HDF5"):
        Capture.open(junk)
    with pytest.raises(CaptureError, match="no such file"):
        Capture.open(tmp_path / "nope.h5")


@pytest.mark.parametrize("kwargs, message", [
    ({"adc": np.zeros((1, 2, 3), np.complex64)}, "does not match the radar"),
    ({"t": 0.0}, "is not finite and after"),
    ({"world_T_radar": np.full((4, 4), np.nan)}, "non-finite"),
    ({"adc": np.full(RADAR.frame_shape, np.nan, np.complex64)}, "non-finite samples"),
])
def test_writer_rejects_bad_frames_and_keeps_what_was_written(tmp_path, kwargs, message):
    p = tmp_path / "w.capture.h5"
    w = CaptureWriter(p, radar=RADAR, source="sim")
    w.append(frame(0), 0.0, pose(0))
    args = {"adc": frame(1), "t": 0.05, "world_T_radar": pose(1), **kwargs}
    with pytest.raises(ValueError, match=message):
        w.append(**args)
    w.close()
    with Capture.open(p) as cap:
        assert cap.num_frames == 1


def test_empty_ground_truth_rejected(tmp_path):
    with CaptureWriter(tmp_path / "e.capture.h5", radar=RADAR, source="sim") as w:
        with pytest.raises(ValueError, match="non-empty"):
            w.set_ground_truth(np.zeros((0, 3)))


def test_info_cli(tmp_path, capsys):
    from millipcd.cli.main import main

    p = write(tmp_path / "a.capture.h5")
    assert main(["info", str(p), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["frames"] == 5 and s["source"] == "sim" and s["radar"]["tx"] == 3
    assert main(["info", str(p)]) == 0
    assert "5 over" in capsys.readouterr().out
    assert main(["info", str(tmp_path / "missing.h5")]) == 1
    assert "missing.h5: no such file" in capsys.readouterr().err


def test_extras_columns_are_named_and_survive_resume(tmp_path):
    path = tmp_path / "cols.capture.h5"
    cols = {"path_counts": ("specular", "diffuse", "through_wall", "total")}
    with CaptureWriter(path, radar=RADAR, source="sim") as w:
        w.append(frame(0), 0.0, pose(0), extras={"path_counts": np.array([1, 2, 3, 6]), "keyframe": 0},
                 extras_columns=cols)
    with CaptureWriter(path, radar=RADAR, source="sim", resume=True) as w:
        w.append(frame(1), 0.1, pose(1), extras={"path_counts": np.array([0, 1, 1, 2]), "keyframe": 0})
    with Capture.open(path) as cap:
        assert cap.extras_columns() == cols
        table = cap.path_stats("path_counts")
        assert list(table["through_wall"]) == [3, 1] and list(table["total"]) == [6, 2]
    with pytest.raises(ValueError, match="names 3 columns"):
        with CaptureWriter(tmp_path / "bad.capture.h5", radar=RADAR, source="sim") as w:
            w.append(frame(0), 0.0, pose(0), extras={"path_counts": np.arange(4)},
                     extras_columns={"path_counts": ("a", "b", "c")})
