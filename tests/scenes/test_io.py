"""Scene folders: contract layout, round trip, bit-for-bit determinism, one-line errors on bad folders."""

import hashlib
import json
import shutil

import numpy as np
import pytest
import trimesh

import scenes
from scenes.io import read_point_ply


@pytest.fixture(scope="module")
def saved(tmp_path_factory, drywall):
    out = tmp_path_factory.mktemp("scene") / "drywall"
    drywall.save(out, preview=False)
    return out


def digest(folder):
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_folder_follows_the_contract(saved, drywall):
    meta = json.loads((saved / "room.json").read_text())
    for key in ("format_version", "name", "seed", "style", "dimensions", "materials", "meshes", "objects", "floor_polygon"):
        assert key in meta
    assert meta["format_version"] == 1
    for entry in meta["meshes"]:
        assert (saved / entry["file"]).is_file() and entry["file"] == f"meshes/{entry['material']}.ply"
        assert meta["materials"][entry["material"]]["itu"] in scenes.ITU_60GHZ
    assert {m["material"] for m in meta["meshes"]} == set(drywall.materials)
    # plain binary PLY triangle meshes
    head = (saved / meta["meshes"][0]["file"]).read_bytes()[:200]
    assert head.startswith(b"ply\nformat binary_little_endian 1.0\n") and b"property list uchar int vertex_indices" in head


def test_round_trip(saved, drywall):
    room = scenes.load(saved)
    assert room.name == drywall.name and set(room.meshes) == set(drywall.meshes)
    for g, m in drywall.meshes.items():
        assert np.array_equal(room.meshes[g].vertices, m.vertices.astype(np.float32))
        assert np.array_equal(room.meshes[g].faces, m.faces)
        assert room.meshes[g].is_watertight
    P0, N0 = drywall.ground_truth
    P1, N1 = room.ground_truth
    assert P1.dtype == np.float32 and np.array_equal(P0, P1) and np.array_equal(N0, N1)
    assert room.materials == drywall.materials
    xy = np.random.default_rng(0).uniform([-0.5, -0.5], [4.5, 4.0], (500, 2))
    assert np.array_equal(room.walkable(xy, 0.3), drywall.walkable(xy, 0.3))
    assert np.allclose(room.bounds, drywall.bounds, atol=1e-6)


def test_writing_is_bit_for_bit_deterministic(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    scenes.generate(7, "B").save(a, preview=False)
    scenes.generate(7, "B").save(b, preview=False)
    da = digest(a)
    assert da == digest(b) and "ground_truth.ply" in da and len(da) >= 5


_MITSUBA_CHECK = """
import json, sys
import mitsuba as mi
mi.set_variant("scalar_rgb")
out = {}
for ply in sys.argv[1:]:
    shape = mi.load_dict({"type": "ply", "filename": ply, "face_normals": True})
    bb = shape.bbox()
    out[ply] = [shape.face_count(), [bb.min[0], bb.min[1], bb.min[2]]]
print(json.dumps(out))
"""


def test_meshes_load_in_mitsuba(saved):
    # In a subprocess: a Mitsuba variant set here would stay set for the rest of the test session, and
    # Sionna RT (tests/sim) then runs in that variant instead of its own and fails.
    pytest.importorskip("mitsuba")
    import json
    import subprocess
    import sys

    plys = sorted(str(p) for p in (saved / "meshes").glob("*.ply"))
    r = subprocess.run([sys.executable, "-c", _MITSUBA_CHECK, *plys], capture_output=True, text=True, check=True)
    loaded = json.loads(r.stdout.strip().splitlines()[-1])
    for ply in plys:
        ref = trimesh.load(ply, process=False)
        faces, lo = loaded[ply]
        assert faces == len(ref.faces)
        assert np.allclose(lo, ref.bounds[0], atol=1e-5)


@pytest.mark.parametrize("breakage, error, words", [
    ("rm room.json", FileNotFoundError, "room.json"),
    ("garble room.json", ValueError, "not valid JSON"),
    ("drop key", ValueError, "missing key"),
    ("rm mesh", FileNotFoundError, "metal.ply"),
    ("truncate gt", ValueError, "ground_truth.ply"),
    ("bad version", ValueError, "format_version"),
])
def test_broken_folder_is_a_one_line_error(saved, tmp_path, breakage, error, words):
    d = tmp_path / "room"
    shutil.copytree(saved, d)
    meta = json.loads((d / "room.json").read_text())
    if breakage == "rm room.json":
        (d / "room.json").unlink()
    elif breakage == "garble room.json":
        (d / "room.json").write_text("{not json")
    elif breakage == "drop key":
        del meta["materials"]
        (d / "room.json").write_text(json.dumps(meta))
    elif breakage == "rm mesh":
        (d / "meshes" / "metal.ply").unlink()
    elif breakage == "truncate gt":
        data = (d / "ground_truth.ply").read_bytes()
        (d / "ground_truth.ply").write_bytes(data[: len(data) // 2])
    elif breakage == "bad version":
        meta["format_version"] = 99
        (d / "room.json").write_text(json.dumps(meta))
    with pytest.raises(error, match=words) as e:
        scenes.load(d)
    assert "\n" not in str(e.value)


def test_ground_truth_ply_has_normals(saved):
    P, N = read_point_ply(saved / "ground_truth.ply")
    assert P.shape == N.shape and P.shape[1] == 3 and np.allclose(np.linalg.norm(N, axis=1), 1)


def test_older_folders_of_upright_boxes_load_and_new_parts_round_trip(tmp_path):
    from scenes.geometry import Obj, Part
    from scenes.room import Room

    poly = np.array([[0, 0], [3, 0], [3, 2], [0, 2]], float)
    old = Obj("crate", "box", [Part("wood", (1.0, 1.0, 0.2), (0.4, 0.3, 0.4), 0.3, "crate")])
    new = Obj("leg", "leg", [Part("metal", (2.0, 1.0, 0.1), (0.05, 0.04, 0.3), 0.2, "leg", 1.4, 0.1, "cylinder")])
    Room("mixed", poly, 2.5, [], [old, new], seed=1).save(tmp_path / "r", preview=False)
    meta = json.loads((tmp_path / "r" / "room.json").read_text())
    parts = {o["name"]: o["parts"][0] for o in meta["objects"]}
    assert set(parts["crate"]) == {"material", "center", "size", "yaw"}          # the keys older folders carry
    assert parts["leg"]["shape"] == "cylinder" and parts["leg"]["pitch"] == pytest.approx(1.4)
    room = scenes.load(tmp_path / "r")
    crate, leg = (o.parts[0] for o in room.objects)
    assert (crate.pitch, crate.roll, crate.shape) == (0.0, 0.0, "box") and crate.upright
    assert (leg.shape, leg.pitch, leg.roll) == ("cylinder", 1.4, 0.1)
    assert np.allclose(leg.mesh().vertices, new.parts[0].mesh().vertices)
