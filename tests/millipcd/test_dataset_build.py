"""`dataset build` on tiny simulated rooms: manifest, split by room, resume after an interruption."""

import json
import tempfile

import numpy as np
import pytest

from millipcd.patches import PatchConfig
from millipcd.workflows.dataset import BuildConfig, build_dataset, split_of

pytestmark = pytest.mark.slow

CFG = BuildConfig(style="A", rooms=2, seed=1, patch=PatchConfig(poses=12, input_points=64, output_points=128,
                                                                min_input_points=4),
                  patches_per_room=2, split=(1, 0, 1), sim={"num_loops": 1, "trace": {"rays": 2000}})


def _same_dataset(a_dir, b_dir):
    """Same manifest and patches. Two simulations of one room agree to ~2e-5 (Sionna's multithreaded sums
    flip the odd 16-bit rounding), which can move a detection: coarse-point counts may differ by a few and
    the sampled inputs are compared as clouds; everything else must be identical."""
    from millipcd.metrics import l1_chamfer

    def strip(m):
        return [{k: v for k, v in p.items() if k != "coarse_points"} for p in m["patches"]]

    ma, mb = (json.loads((d / "dataset.json").read_text()) for d in (a_dir, b_dir))
    assert strip(ma) == strip(mb)
    assert {k: v for k, v in ma.items() if k != "patches"} == {k: v for k, v in mb.items() if k != "patches"}
    for p in ma["patches"]:
        a, b = np.load(a_dir / p["file"]), np.load(b_dir / p["file"])
        np.testing.assert_array_equal(a["gt"], b["gt"])
        np.testing.assert_array_equal(a["origin"], b["origin"])
        assert l1_chamfer(a["input"], b["input"]) < 0.05


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "full"
    return out, build_dataset(out, CFG, progress=False)


def test_manifest_and_split_by_room(built):
    out, m = built
    assert m["_errors"] == []
    assert [r["room"] for r in m["rooms"]] == ["room_00000", "room_00001"]
    assert {r["room"]: r["split"] for r in m["rooms"]} == {"room_00000": "train", "room_00001": "test"}
    assert {p["split"] for p in m["patches"] if p["room"] == "room_00000"} == {"train"}
    assert m["input_points"] == 64 and m["output_points"] == 128
    for p in m["patches"]:
        d = np.load(out / p["file"])
        assert d["input"].shape == (64, 3) and d["gt"].shape == (128, 3)
        assert p["frames"][1] - p["frames"][0] == 12
    assert split_of(7, (8, 1, 1)) == "train" and split_of(8, (8, 1, 1)) == "val" and split_of(19, (8, 1, 1)) == "test"


def test_other_settings_into_same_folder_is_an_error(built):
    out, _ = built
    with pytest.raises(ValueError, match="built with other settings"):
        build_dataset(out, BuildConfig(style="B", rooms=1), progress=False)


def test_interrupted_build_resumes_to_the_same_manifest(built, tmp_path, monkeypatch):
    import millipcd.capture as capture

    out_full, _ = built
    out = tmp_path / "resumed"
    original = capture.CaptureWriter.append_frames
    calls = {"n": 0}

    def dying_append(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 5:           # room 0 (24 frames: 3 blocks) is done; die inside room 1's scan
            raise KeyboardInterrupt
        return original(self, *a, **k)

    monkeypatch.setattr(capture.CaptureWriter, "append_frames", dying_append)
    with pytest.raises(KeyboardInterrupt):
        build_dataset(out, CFG, progress=False)
    monkeypatch.setattr(capture.CaptureWriter, "append_frames", original)
    assert (out / "patches" / "room_00000" / "done.json").exists()
    assert not (out / "patches" / "room_00001" / "done.json").exists()
    build_dataset(out, CFG, progress=False)
    _same_dataset(out_full, out)
    assert not list(out.rglob("*.tmp*"))


def test_a_capture_cut_before_its_first_frame_is_simulated_again(built, tmp_path):
    """A worker that died while its capture held only the file's first bytes (no frame, no index) leaves a
    file nothing can resume from: the next build simulates that room again."""
    import os
    import shutil

    out_full, _ = built
    out = tmp_path / "cut"
    shutil.copytree(out_full, out)
    shutil.rmtree(out / "patches" / "room_00001")
    os.truncate(out / "captures" / "room_00001.capture.h5", 48)
    m = build_dataset(out, CFG, progress=False)
    assert m["_errors"] == []
    _same_dataset(out_full, out)


def test_ray_build_matches_local_build(built, tmp_path):
    ray = pytest.importorskip("ray", reason="Ray is the optional extra millipcd[ray]")
    out_full, _ = built
    out = tmp_path / "ray"
    # room 0 is taken from the local build; Ray builds room 1 (one task is enough to test the path, and
    # every room is the same function)
    import shutil

    for sub in ("rooms/room_00000", "patches/room_00000"):
        shutil.copytree(out_full / sub, out / sub)
    (out / "captures").mkdir()
    shutil.copy(out_full / "captures/room_00000.capture.h5", out / "captures")
    try:
        m = build_dataset(out, CFG, ray_address="local", progress=False)   # starts a local Ray instance
    finally:
        ray.shutdown()
    assert m["_errors"] == []
    _same_dataset(out_full, out)


@pytest.fixture
def ray_cluster(tmp_path_factory):
    """A real one-CPU Ray cluster on loopback, as a user's `ray start --head` makes one: its address.

    ``ray start --block`` in a child process, so that ending that process (SIGTERM) stops the raylet,
    GCS and workers it started, and nothing else (``ray stop`` would stop every Ray on the machine). One CPU:
    one worker process runs the rooms' tasks one after the other (the simulator is imported once). No log
    monitor (the build does not forward workers' logs) and no drain on SIGTERM (Ray waits up to 30 s for a
    draining node by default)."""
    import os
    import shutil
    import signal
    import socket
    import subprocess
    import sys
    import time
    from pathlib import Path

    pytest.importorskip("ray", reason="Ray is the optional extra millipcd[ray]")
    ray_bin = shutil.which("ray") or str(Path(sys.executable).with_name("ray"))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    root = str(Path(__file__).resolve().parents[2])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep),
           "RAY_USAGE_STATS_ENABLED": "0", "RAY_GRACEFUL_SHUTDOWN_DRAIN_TIMEOUT_S": "0", "PYTHONUNBUFFERED": "1"}
    temp = Path(tempfile.mkdtemp(prefix="ray-", dir="/tmp"))   # short: Ray's socket paths have a length limit
    log = tmp_path_factory.mktemp("ray-log") / "ray-start.log"
    with open(log, "w") as fh:
        proc = subprocess.Popen([ray_bin, "start", "--head", "--block", "--num-cpus", "1", "--port", str(port),
                                 "--node-ip-address", "127.0.0.1", "--include-dashboard", "false",
                                 "--include-log-monitor", "false", "--disable-usage-stats", "--temp-dir", str(temp)],
                                stdout=fh, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    address = f"127.0.0.1:{port}"
    try:
        # "Ray runtime started" comes once the raylet has registered: the GCS port alone opens before that,
        # and a driver connecting then finds no node
        deadline = time.time() + 300
        while "Ray runtime started" not in log.read_text():
            if proc.poll() is not None or time.time() > deadline:
                raise RuntimeError(f"ray start did not come up: {log.read_text()[-2000:]}")
            time.sleep(0.5)
        yield address
    finally:
        os.killpg(proc.pid, signal.SIGTERM)      # its own session: the head and the processes it started
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        shutil.rmtree(temp, ignore_errors=True)


def test_ray_cluster_build_matches_local_build(built, tmp_path, ray_cluster):
    """`dataset build --ray ADDRESS` against a real cluster (`ray start --head`, one CPU, loopback): both
    rooms built there as tasks, the same dataset as the local build."""
    import ray

    out_full, _ = built
    out = tmp_path / "cluster"
    try:
        m = build_dataset(out, CFG, ray_address=ray_cluster, progress=False)   # what `--ray ADDRESS` calls
        assert ray.cluster_resources().get("CPU") == 1.0                      # the cluster's, not a new one
    finally:
        ray.shutdown()
    assert m["_errors"] == []
    _same_dataset(out_full, out)


def test_derive_recuts_the_same_captures_without_simulating(built, tmp_path, monkeypatch):
    """A re-cut with unchanged settings reproduces the build's patches exactly; a re-cut with longer
    patches keeps rooms and splits, simulates nothing and writes nothing into the source."""
    import sim.simulate
    from millipcd.workflows.dataset import derive_dataset

    src, m = built

    def no_sim(*a, **k):
        raise AssertionError("derive_dataset must not simulate")

    monkeypatch.setattr(sim.simulate, "simulate", no_sim)
    before = {p: p.stat().st_mtime_ns for p in (src / "captures").iterdir()}
    same = derive_dataset(src, tmp_path / "same", progress=False)
    assert same["_errors"] == [] and [p["file"] for p in same["patches"]] == [p["file"] for p in m["patches"]]
    for p in m["patches"]:
        a, b = np.load(src / p["file"]), np.load(tmp_path / "same" / p["file"])
        for key in ("input", "gt", "origin"):
            np.testing.assert_array_equal(a[key], b[key])
    long = derive_dataset(src, tmp_path / "long", progress=False, poses=24, output_points=256)
    assert long["_errors"] == [] and long["poses"] == 24 and long["output_points"] == 256
    assert {r["room"]: r["split"] for r in long["rooms"]} == {r["room"]: r["split"] for r in m["rooms"]}
    assert [p["frames"] for p in long["patches"]] == [[0, 24], [0, 24]]     # 24-frame captures: one patch each
    assert np.load(tmp_path / "long" / long["patches"][0]["file"])["gt"].shape == (256, 3)
    assert {p: p.stat().st_mtime_ns for p in (src / "captures").iterdir()} == before
    with pytest.raises(ValueError, match="captures have 24 frames, fewer than 48 poses"):
        derive_dataset(src, tmp_path / "too_long", progress=False, poses=48)
    with pytest.raises(ValueError, match="not a simulated dataset"):
        derive_dataset(tmp_path / "nowhere", tmp_path / "x", progress=False)


def test_derive_cli_changes_only_what_it_is_given(built, tmp_path, capsys):
    from millipcd.cli.main import main

    src, _ = built
    assert main(["dataset", "derive", str(src), "-o", str(tmp_path / "d"), "--output-points", "256"]) == 0
    assert "2 rooms" in capsys.readouterr().out
    build = json.loads((tmp_path / "d" / "build.json").read_text())
    assert build["patch"] == {**json.loads((src / "build.json").read_text())["patch"], "output_points": 256}


def test_cli_build_on_a_tiny_configuration_matches_the_library(built, tmp_path, capsys):
    """`millipcd dataset build` with CFG's settings for one room writes room 0 of the library's build:
    the same manifest entries and ground truth (inputs to simulation rounding, see _same_dataset)."""
    from millipcd.cli.main import main

    out = tmp_path / "cli"
    rc = main(["dataset", "build", "-o", str(out), "--style", "A", "--rooms", "1", "--seed", "1",
               "--poses", "12", "--input-points", "64", "--output-points", "128", "--min-input-points", "4",
               "--patches-per-room", "2", "--split", "1:0:1", "--loops", "1", "--rays", "2000"])
    assert rc == 0, capsys.readouterr().err
    assert ": 1 room, " in capsys.readouterr().out   # issue-19: plurals in CLI summaries
    lib_dir, lib = built
    cli = json.loads((out / "dataset.json").read_text())
    lib_patches = [p for p in lib["patches"] if p["room"] == "room_00000"]
    assert len(lib_patches) > 0
    assert [{k: v for k, v in p.items() if k != "coarse_points"} for p in cli["patches"]] == \
        [{k: v for k, v in p.items() if k != "coarse_points"} for p in lib_patches]
    for p in cli["patches"]:
        a, b = np.load(out / p["file"]), np.load(lib_dir / p["file"])
        np.testing.assert_array_equal(a["gt"], b["gt"])
        assert a["input"].shape == (64, 3)


def test_a_failing_room_is_reported_and_a_bug_stops_the_build(tmp_path, monkeypatch):
    """The same rule with one worker as with several (ROOM_ERRORS): a room's ValueError is reported and the
    build goes on; a TypeError (a bug) stops it. The task leaves torch's thread count as it found it."""
    import torch

    from millipcd.workflows import dataset as wd

    def failing(out, index, cfg, name, progress):
        if index == 0:
            raise ValueError("no walkable space")
        raise TypeError("a bug")

    monkeypatch.setattr(wd, "_build_room", failing)
    threads = torch.get_num_threads()
    with pytest.raises(ValueError, match="no walkable space"):
        wd.build_room(tmp_path / "x", 0, CFG.to_dict(), progress=False)
    assert torch.get_num_threads() == threads
    cfg1 = BuildConfig.from_dict({**CFG.to_dict(), "rooms": 1})
    m = build_dataset(tmp_path / "one", cfg1, progress=False)
    assert m["_errors"] == ["room_00000: no walkable space"] and m["patches"] == []
    with pytest.raises(TypeError, match="a bug"):
        build_dataset(tmp_path / "two", CFG, progress=False)
