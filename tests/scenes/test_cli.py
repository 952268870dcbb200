"""``millipcd room ...`` subcommands."""

import json

import numpy as np

import scenes
from millipcd.cli.main import main


def test_room_list(capsys):
    assert main(["room", "list"]) == 0
    out = capsys.readouterr().out
    for name in ("small_office", "corridor", "cabinet_behind_drywall"):
        assert name in out


def test_room_builtin_writes_a_loadable_folder_with_preview(tmp_path, capsys):
    out = tmp_path / "office"
    assert main(["room", "builtin", "small_office", "-o", str(out)]) == 0
    assert "small_office" in capsys.readouterr().out
    png = (out / "preview.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000
    room = scenes.load(out)
    assert room.name == "small_office" and len(room.ground_truth[0]) > 100000


def test_room_generate_is_reproducible(tmp_path):
    for d in ("a", "b"):
        assert main(["room", "generate", "--seed", "7", "--style", "B", "-o", str(tmp_path / d), "--no-preview"]) == 0
    ja, jb = (json.loads((tmp_path / d / "room.json").read_text()) for d in ("a", "b"))
    assert ja == jb and ja["seed"] == 7 and ja["style"] == "B"
    assert np.array_equal(scenes.load(tmp_path / "a").ground_truth[0], scenes.load(tmp_path / "b").ground_truth[0])


def test_room_generate_clutter_density(tmp_path):
    for d, density in (("none", "0"), ("dense", "3")):
        args = ["room", "generate", "--seed", "27", "--clutter", density, "-o", str(tmp_path / d), "--no-preview"]
        assert main(args) == 0
    count = {d: sum("_clutter_" in o["name"] for o in json.loads((tmp_path / d / "room.json").read_text())["objects"])
             for d in ("none", "dense")}
    assert count["none"] == 0 and count["dense"] > 12


def test_errors_are_one_line(tmp_path, capsys):
    assert main(["room", "builtin", "castle", "-o", str(tmp_path / "x")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "castle" in err and "small_office" in err


def test_scenes_imports_no_simulator_or_torch():
    import subprocess
    import sys

    code = ("import sys, scenes; scenes.builtin('corridor').meshes; "
            "print(sorted(m for m in ('sionna', 'mitsuba', 'drjit', 'torch', 'sim') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
