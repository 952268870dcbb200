"""`millipcd specularity` on a tiny configuration: known facts of each class of paths."""

import json

import numpy as np
import pytest

from millipcd.cli.main import main


@pytest.fixture(scope="module")
def cabinet_room(tmp_path_factory):
    import scenes

    d = tmp_path_factory.mktemp("rooms") / "cabinet_behind_drywall"
    scenes.builtin("cabinet_behind_drywall").save(d, preview=False)
    return d


@pytest.mark.parametrize("ideal", [False, True], ids=["receiver", "ideal-receiver"])
def test_specularity_on_the_cabinet_behind_drywall(cabinet_room, tmp_path, capsys, ideal):
    out = tmp_path / "study"
    assert main(["specularity", str(cabinet_room), "-o", str(out), "--seconds", "0.4", "--wall", "1", "--quiet"]
                + ["--ideal-receiver"] * ideal) == 0
    printed = capsys.readouterr().out
    assert "[specularity] 4/4 all" in printed                               # progress, stage by stage
    f = json.loads((out / "specularity.json").read_text())
    assert (out / "report.md").read_text().startswith("# Specularity study: cabinet_behind_drywall")
    assert (out / "specularity.png").stat().st_size > 10_000
    v = f["variants"]
    assert set(v) == {"specular", "diffuse", "through_wall", "all"}
    # a wall seen specularly is a single point per frame; diffuse scatter spreads over it
    assert v["specular"]["walls"]["wall1"]["points_per_frame"] <= 2.0
    assert v["specular"]["points_per_visible_wall_per_frame"] < v["diffuse"]["points_per_visible_wall_per_frame"]
    # through-wall returns alone: points behind the east wall (x = 4.0 m inner face), on the cabinet and the
    # wall's outer face, i.e. outside the room but on real surfaces
    tw = v["through_wall"]
    assert tw["points"] > 0 and tw["outside_share"] > 0.1 and tw["outside_on_a_surface_share"] > 0.5
    # with the paths alone a specular return lies on the wall it came from; with the receiver model on, its
    # impairments add points off the walls (13 % of the specular-only points outside the room here)
    assert f["receiver"] == ("ideal" if ideal else "IWR6843ISK (sim.receiver defaults)")
    if ideal:
        assert v["specular"]["outside_share"] == 0.0
    else:
        assert v["specular"]["outside_share"] < tw["outside_share"]
    from millipcd.capture import Capture
    from millipcd.imaging import image_capture

    with Capture(out / "through_wall.capture.h5") as cap:
        xyz = image_capture(cap, progress=False).xyz
        counts = cap.path_stats("path_counts")
    assert np.mean(xyz[:, 0] > 4.05) > 0.5                                     # behind the wall's inner face
    assert np.all(counts["specular"] == 0) and np.all(counts["through_wall"] > 0)
    shares = f["path_power_shares"]
    # the cabinet's returns cross the plasterboard twice: a share of a per cent or so of all the power (0.5 % with
    # the fixed S, 0.6 % with the incidence-dependent roughness), next to ~0.5 % specular and the rest diffuse
    assert set(shares) == {"specular", "diffuse", "through_wall"}
    assert 0 < shares["through_wall"] < 0.03 and 0 < shares["specular"] < shares["diffuse"]


def test_specularity_bad_room_dir_is_one_line(tmp_path, capsys):
    assert main(["specularity", str(tmp_path / "nowhere"), "-o", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "millipcd specularity: error:" in err[0]
