"""Bad input a radar user meets first, each one line naming the culprit, and nothing left behind: a folder or
a truncated file where a capture is expected (with how many complete frames it holds and how to go on), a
--device this torch cannot use, numbers that would exhaust memory, a capture grid-scan cannot compare, a
closed pipe; and the demo says which settings differ from `millipcd simulate`'s."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from millipcd.capture import Capture, CaptureError, CaptureWriter
from millipcd.cli.main import main
from millipcd.radar import IWR6843ISK

RADAR = IWR6843ISK.replace(num_loops=1)


def one_line(capsys, argv) -> tuple[int, str]:
    """(exit status, the one line on stderr) of ``millipcd argv``; fails unless stderr is exactly one line."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as e:   # argparse exits
        rc = e.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return rc, lines[0]


def write_frames(path, n, source="sim", provenance=None, close=True):
    """A capture of ``n`` frames; frame k's ADC samples all equal k (a known answer to read back)."""
    w = CaptureWriter(path, RADAR, source, provenance or {"generator": "test"}, overwrite=True)
    for k in range(n):
        w.append(np.full(RADAR.frame_shape, k, np.complex64), k * RADAR.frame_period, np.eye(4))
    if close:
        w.close()
    return w


def cut(path, to, fraction=0.5):
    data = path.read_bytes()
    to.write_bytes(data[: int(len(data) * fraction)])
    return to


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    return write_frames(tmp_path_factory.mktemp("cap") / "scan.capture.h5", 3).path


# ------------------------------------------------------------------------------------------ captures

@pytest.mark.parametrize("argv", [["info", "{d}"], ["image", "{d}", "-o", "{d}/x.ply"], ["view", "{d}"]])
def test_a_folder_where_a_capture_is_expected(tmp_path, capsys, argv):
    rc, line = one_line(capsys, [a.format(d=tmp_path) for a in argv])
    assert rc == 1 and f"{tmp_path}: is a directory" in line


@pytest.mark.parametrize("finished", [False, True], ids=["writer still running", "finished"])
def test_a_truncated_capture_says_how_many_frames_it_holds_and_resumes(tmp_path, capsys, finished):
    # 40 flushed frames (a writer still running or killed, or one that finished) copied only in part: the
    # first half. Known answer: the frames whose ADC bytes all lie in that half.
    w = write_frames(tmp_path / "whole.capture.h5", 40, close=finished)
    cut_file = cut(w.path, tmp_path / "cut.capture.h5")
    w.close()
    half = w.path.stat().st_size / 2
    rc, line = one_line(capsys, ["info", cut_file])
    holds = int(line.split("it holds ")[1].split()[0])
    frame_bytes = np.prod(RADAR.frame_shape) * 8
    assert rc == 1 and line.startswith(f"millipcd info: error: {cut_file}: truncated (")
    assert 0.8 * half / frame_bytes < holds <= half / frame_bytes and "complete frames of 40" in line
    assert "`millipcd simulate` with the same ROOM_DIR and -o resumes it" in line
    with Capture(cut_file, truncated_ok=True) as cap:
        assert cap.truncated and cap.num_frames == holds and cap.provenance == {"generator": "test"}
        assert [complex(cap.adc[k][0, 0, 0, 0]) for k in range(holds)] == list(range(holds))
    # resuming copies the complete frames into a whole file and appends after them
    with CaptureWriter(cut_file, RADAR, "sim", resume=True) as r:
        assert r.num_frames == holds
        r.append(np.full(RADAR.frame_shape, 99, np.complex64), holds * RADAR.frame_period, np.eye(4))
    with Capture(cut_file) as cap:
        assert not cap.truncated and cap.num_frames == holds + 1 and cap.adc[holds][0, 0, 0, 0] == 99


def test_a_capture_cut_before_its_index_ends_says_no_frame_can_be_read(tmp_path, capsys, capture):
    cut_file = tmp_path / "cut.capture.h5"
    cut_file.write_bytes(capture.read_bytes()[:1000])   # the superblock and part of the datasets' headers
    rc, line = one_line(capsys, ["info", cut_file])
    assert rc == 1 and f"{cut_file}: truncated (1,000 of its " in line and "no frame can be read" in line
    with pytest.raises(CaptureError, match="no frame can be read"):
        Capture(cut_file, truncated_ok=True)


def test_provenance_grows_in_place_and_stays_readable(tmp_path):
    from millipcd.capture import PROVENANCE_MAX_FIXED, PROVENANCE_ROOM

    for prov in ({"generator": "test"}, {"files": ["f" * 100] * (PROVENANCE_MAX_FIXED // 100)}):
        w = CaptureWriter(tmp_path / "p.capture.h5", RADAR, "sim", prov, overwrite=True)
        w.append(np.zeros(RADAR.frame_shape, np.complex64), 0.0, np.eye(4))
        w.set_provenance(figures=list(range(500)))   # more than the room of a small one: rewritten, still read
        w.close()
        with Capture(w.path) as cap:
            assert cap.provenance == {**prov, "figures": list(range(500))}
    assert len(json.dumps({"generator": "test", "figures": list(range(500))})) < PROVENANCE_ROOM


# ------------------------------------------------------------------------------------------ options

def test_simulate_refuses_what_is_not_a_capture_name_and_scans_too_long(tmp_path, capsys):
    room = tmp_path / "room"
    for argv, status, text in (
            (["-o", tmp_path / "s.ply"], 1, "s.ply: -o must name a .capture.h5 file"),
            (["-o", tmp_path / "s.capture.h5", "--seconds", "1e9"], 2, "argument --seconds: must be <= 3600"),
            (["-o", tmp_path / "s.capture.h5", "--seconds", "3600", "--fps", "100"], 1,
             "--seconds 3600 at --fps 100 is 360,000 frames, more than the 180,000"),
            (["-o", tmp_path / "s.capture.h5", "--loops", "256"], 2, "argument --loops: must be <= 255"),
            (["-o", tmp_path / "s.capture.h5", "--rays", "100000000"], 2, "argument --rays: must be <= 1e+07")):
        rc, line = one_line(capsys, ["simulate", room, *argv])
        assert (rc, text in line) == (status, True), line
    assert list(tmp_path.iterdir()) == []   # nothing written, not even a folder


def test_hw_import_of_a_folder_names_it(tmp_path, capsys, real_captures):
    dca = real_captures / "iwr6843isk_dca1000_mmwave_eyes"
    rc, line = one_line(capsys, ["hw", "import", "--adc", tmp_path, "--config", dca / "mmwaveDevice.mmwave.json",
                                 "-o", tmp_path / "x.capture.h5"])
    assert rc == 1 and f"{tmp_path}: is a directory, expected a DCA1000 adc_data.bin file" in line


def test_device_is_checked_once_with_what_to_install(monkeypatch, capsys, capture, tmp_path):
    import argparse

    import torch

    from millipcd.cli.types import torch_device

    assert torch_device("cpu") == "cpu"
    monkeypatch.setattr(torch.version, "cuda", None)
    with pytest.raises(argparse.ArgumentTypeError, match=r"cuda: this torch .* is a CPU-only build; .*CUDA build"):
        torch_device("cuda")
    monkeypatch.setattr(torch.version, "cuda", "12.6")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(argparse.ArgumentTypeError, match="cuda:0: torch .* sees no CUDA GPU"):
        torch_device("cuda:0")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    assert torch_device("cuda:0") == "cuda:0"
    with pytest.raises(argparse.ArgumentTypeError, match=r"cuda:1: there is only 1 CUDA device \(cuda:0\)"):
        torch_device("cuda:1")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    # on every command that has --device, before any work
    for argv in (["image", capture, "-o", tmp_path / "x.ply"], ["reconstruct", capture, "-o", tmp_path / "x.ply"],
                 ["train", "--data", tmp_path, "-o", tmp_path / "run"],
                 ["evaluate", "--data", tmp_path, "-o", tmp_path / "rep"], ["study", "-o", tmp_path / "st"]):
        rc, line = one_line(capsys, [*argv, "--device", "cuda"])
        assert rc == 2 and "argument --device: cuda: torch" in line and "sees no CUDA GPU" in line, line
    rc, line = one_line(capsys, ["image", capture, "-o", tmp_path / "x.ply", "--device", "gpu"])
    assert "'gpu' is not a torch device (cpu, cuda, cuda:N or mps)" in line
    assert not (tmp_path / "x.ply").exists()


# ------------------------------------------------------------------------------------------ grid-scan

def test_grid_scan_refuses_a_capture_that_is_not_a_grid_recording_of_the_folder(tmp_path, capsys, grid_dir):
    sim = write_frames(tmp_path / "sim.capture.h5", 2, provenance={"generator": "millipcd simulate"}).path
    grid = "millipcd 0.1.0 hw import-grid"
    other = write_frames(tmp_path / "other.capture.h5", 2, source="iwr6843",
                         provenance={"generator": grid, "folder": "/data/another_scan/sardata"}).path
    ours = write_frames(tmp_path / "ours.capture.h5", 1, source="iwr6843",
                        provenance={"generator": grid, "folder": str(grid_dir / "sardata")}).path
    out = tmp_path / "out"
    rc, line = one_line(capsys, ["hw", "grid-scan", sim, "--recording", grid_dir, "-o", out])
    assert rc == 1 and f"{sim}: not a grid recording (made by 'millipcd simulate')" in line
    rc, line = one_line(capsys, ["hw", "grid-scan", other, "--recording", grid_dir, "-o", out])
    assert rc == 1 and f"{other}: a grid recording of /data/another_scan/sardata, not of {grid_dir}" in line
    assert not out.exists()
    from millipcd.workflows.real_grid import check_grid_capture

    with Capture(ours) as cap:
        check_grid_capture(cap, grid_dir)   # its own recording passes


# ------------------------------------------------------------------------------------------ leftovers, pipes

def test_a_failed_command_leaves_nothing_behind(tmp_path, capsys):
    out = tmp_path / "new" / "demo"
    rc, line = one_line(capsys, ["demo", "-o", out, "--room", "bogus"])
    assert rc == 1 and "unknown built-in room 'bogus'" in line
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "there").mkdir()   # a folder that was there before stays
    rc, _ = one_line(capsys, ["demo", "-o", tmp_path / "there", "--room", "bogus"])
    assert rc == 1 and (tmp_path / "there").is_dir()


def test_a_closed_pipe_is_no_traceback(tmp_path):
    big = write_frames(tmp_path / "big.capture.h5", 1, provenance={"files": ["f" * 100] * 3000}).path
    p = subprocess.Popen([sys.executable, "-m", "millipcd.cli.main", "info", "--json", str(big)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout.read(1) == b"{"   # the reader takes one byte and goes away, as `| head -c 1` does
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 141 and err == "", err
    assert len(json.dumps({"files": ["f" * 100] * 3000})) > 65536   # more than a pipe's buffer


def test_demo_prints_the_settings_it_changes():
    from millipcd.workflows.demo import DEMO_LOOPS, settings_text
    from sim.simulate import SimConfig

    text = settings_text(SimConfig(seconds=8.0, num_loops=DEMO_LOOPS), "out/demo/room", "out/demo/scan.capture.h5")
    assert text == ("the scan is `millipcd simulate out/demo/room -o out/demo/scan.capture.h5 --seconds 8 --loops 2`, "
                    "which differs from simulate's defaults in: --seconds 8 (default 15); 2 chirp loops per frame as "
                    "the shipped weights were trained (simulate's default 4)")
    assert settings_text(SimConfig(), "r", "s") == "the scan is `millipcd simulate r -o s`"


def test_leftovers_keep_a_capture_with_frames(tmp_path):
    from millipcd.cli.main import _new_outputs, _remove_leftovers

    class Args:
        output = str(tmp_path / "a" / "b" / "scan.capture.h5")
        html = str(tmp_path / "page" / "v.html")

    created = _new_outputs(Args)
    assert created == [(Path(Args.output), tmp_path / "a"), (Path(Args.html), tmp_path / "page")]
    write_frames(Args.output, 0)                 # an empty capture, and an empty file in a new folder
    Path(Args.html).parent.mkdir()
    Path(Args.html).write_text("")
    _remove_leftovers(created)
    assert list(tmp_path.iterdir()) == []
    write_frames(Args.output, 2)                 # two frames: simulate resumes it, so it stays
    _remove_leftovers(created)
    assert Capture(Args.output).num_frames == 2
