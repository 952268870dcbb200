"""``millipcd image``: the same output whatever the thread count; frames with NaN named; plain progress."""

import h5py
import numpy as np
import pytest
import torch

from millipcd.cli.main import main
from millipcd.radar import IWR6843ISK
from millipcd.testing.synthetic import box_room_reflectors, look_at, write_point_target_capture


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    path = tmp_path_factory.mktemp("img") / "scan.capture.h5"
    radar = IWR6843ISK.replace(num_loops=2)
    T = np.stack([look_at((1.0 + 0.03 * k, 2.0, 1.5), (5.0, 2.0 + 0.02 * k, 1.2)) for k in range(6)])
    return write_point_target_capture(path, radar, box_room_reflectors(spacing=0.5), T, noise_std=3e-3, seed=1)


def test_same_output_whatever_the_thread_count(capture, tmp_path, capsys):
    n = torch.get_num_threads()
    try:
        outs = []
        for threads in (1, 3, 1):
            torch.set_num_threads(threads)
            out = tmp_path / f"t{threads}_{len(outs)}.ply"
            assert main(["image", str(capture), "-o", str(out), "--no-progress"]) == 0
            outs.append(out.read_bytes())
    finally:
        torch.set_num_threads(n)
    assert outs[0] == outs[1] == outs[2]
    assert "points (frame mode, from 6 frames)" in capsys.readouterr().out


def test_frames_with_nan_are_named(capture, tmp_path, capsys):
    bad = tmp_path / "nan.capture.h5"
    bad.write_bytes(capture.read_bytes())
    with h5py.File(bad, "r+") as f:
        x = f["adc"][2]
        x[0, 0, 0, 3] = np.nan
        f["adc"][2] = x
    assert main(["image", str(bad), "-o", str(tmp_path / "x.ply"), "--no-progress"]) == 0
    out = capsys.readouterr()
    assert "from 5 frames" in out.out
    assert out.err.strip() == (f"millipcd image: warning: {bad}: 1 of 6 frames left out: their ADC samples "
                               "contain NaN or inf (frame 2)")


def test_progress_in_a_log_is_plain_lines():
    import io

    import tqdm

    from millipcd.progress import plain_tqdm

    log = io.StringIO()
    bar = plain_tqdm(tqdm.std.tqdm, interval=0)(total=5, desc="imaging", unit="frame", file=log, leave=False)
    for _ in range(5):
        bar.update(1)
    bar.close()
    text = log.getvalue()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert lines[0].startswith("imaging:   0%") and lines[-1].startswith("imaging: 100%") and "5/5" in lines[-1]
