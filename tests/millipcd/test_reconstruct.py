"""`reconstruct` on a short simulated scan of the built-in office.

The pipeline (imaging -> patches -> network -> back to the world frame -> fusion) is checked with a
network that has seen this scan's own patches: if a frame transform or the fusion were wrong, its points
would not land on the room's surfaces. The shipped weights are checked to load and run through the CLI.
"""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from millipcd.cli.main import main
from millipcd.pointcloud import PointCloud

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def office(tmp_path_factory):
    import scenes
    from sim.raytrace import TraceOptions
    from sim.simulate import SimConfig, simulate

    d = tmp_path_factory.mktemp("rec")
    scenes.builtin("small_office").save(d / "room", preview=False)
    simulate(d / "room", d / "scan.capture.h5", SimConfig(seconds=3.0, seed=3, num_loops=2,
                                                          trace=TraceOptions(rays=5000)), progress=False)
    return d, scenes.load(d / "room")


def _distances(points, gt):
    return cKDTree(gt).query(points)[0]


def test_reconstruct_puts_an_overfit_networks_points_on_the_surfaces(office, tmp_path):
    """A small local-decoder network trained on this scan's own patches: its fused reconstruction lies on
    the room's surfaces (precision at 0.2 m at least the coarse cloud's) and covers more of them."""
    import torch

    import scenes
    from millipcd.capture import Capture
    from millipcd.data import write_manifest, write_patch
    from millipcd.imaging import image_capture
    from millipcd.metrics import gate_to_range, precision_recall_f
    from millipcd.model import load_checkpoint
    from millipcd.patches import PatchConfig, make_patches
    from millipcd.reconstruct import reconstruct_capture
    from millipcd.train import train

    d, room = office
    torch.set_num_threads(1)
    cfg = PatchConfig(poses=50, stride=25, input_points=256, output_points=512, min_input_points=16,
                      input_max_range=5.0)
    with Capture(d / "scan.capture.h5") as cap:
        gt_all = cap.ground_truth
        gt = gt_all[scenes.visible_points(room, cap.world_T_radar, max_range=5.0, points=gt_all)]
        coarse = image_capture(cap, progress=False)
        entries = []
        for k, p in make_patches(coarse, cap.world_T_radar, gt_all,
                                 lambda P: scenes.visible_points(room, P, max_range=5.0, points=gt_all), cfg, seed=0):
            write_patch(tmp_path / "ds" / f"{k}.npz", p.input, p.gt, p.origin, p.input_intensity, p.positions)
            entries.append({"file": f"{k}.npz", "split": "train"})
        write_manifest(tmp_path / "ds", entries, 256, 512, poses=50)
        summary = train(tmp_path / "ds", tmp_path / "run", preset="surface", epochs=40, batch_size=8, lr=3e-3,
                        augment=False, val_every=40, progress=False,
                        model_options={"score_edge_channels": [32, 32], "score_embed": 64, "up_channels": 64})
        model, _ = load_checkpoint(summary["last"])
        dense, info = reconstruct_capture(cap, model, poses=50, progress=False, input_max_range=5.0, coarse=coarse)
        positions = cap.world_T_radar[:, :3, 3]
    assert info["patches"] == len(entries) and len(dense) > 300
    p_dense, r_dense, _ = precision_recall_f(dense.xyz, gt, 0.2)
    p_coarse, r_coarse, _ = precision_recall_f(coarse.xyz[gate_to_range(coarse.xyz, positions, 5.0)], gt, 0.2)
    # on the surfaces (a wrong frame transform or fusion would put them beside them), and more of them
    assert p_dense >= max(0.7, p_coarse - 0.05), (p_dense, p_coarse)
    assert r_dense > r_coarse + 0.05, (r_dense, r_coarse)
    assert np.ptp(dense.xyz[:, 0]) > 2.0 and np.ptp(dense.xyz[:, 1]) > 2.0      # not collapsed


def test_reconstruct_cli_with_the_shipped_weights(office, tmp_path, capsys):
    from millipcd.capture import Capture
    from millipcd.model.checkpoint import read_checkpoint
    from millipcd.weights import default_checkpoint

    d, _ = office
    assert read_checkpoint(default_checkpoint())["dataset"]["poses"] == 250
    out = tmp_path / "dense.ply"
    assert main(["reconstruct", str(d / "scan.capture.h5"), "-o", str(out), "--no-layout"]) == 0
    assert "points from" in capsys.readouterr().out
    dense = PointCloud.load(out)
    with Capture(d / "scan.capture.h5") as cap:
        gt = cap.ground_truth
    assert len(dense) > 100
    # in the world frame, inside the room (a patch left in its own frame would sit around the origin)
    assert np.all(np.median(dense.xyz, 0) > gt.min(0)) and np.all(np.median(dense.xyz, 0) < gt.max(0))
    # --network-only: the network's points without the coarse points it left unexplained (support 0), a subset
    net = tmp_path / "net.ply"
    assert main(["reconstruct", str(d / "scan.capture.h5"), "-o", str(net), "--no-layout", "--network-only"]) == 0
    net_only = PointCloud.load(net)
    assert 0 < len(net_only) < len(dense) and len(dense) - len(net_only) == (dense.attributes["support"] == 0).sum()
    # --keep-threshold: a stricter threshold keeps a subset of the same children (up to the 3 cm fusion voxels,
    # whose representatives move with what falls in them); outside (0, 1) is an error
    strict = tmp_path / "strict.ply"
    assert main(["reconstruct", str(d / "scan.capture.h5"), "-o", str(strict), "--keep-threshold", "0.95",
                 "--no-layout", "--network-only"]) == 0
    kept = PointCloud.load(strict)
    assert 0 < len(kept) < len(net_only)
    from scipy.spatial import cKDTree

    assert cKDTree(net_only.xyz).query(kept.xyz)[0].max() < 0.03 * 3 ** 0.5
    with pytest.raises(SystemExit):
        main(["reconstruct", str(d / "scan.capture.h5"), "-o", str(strict), "--keep-threshold", "1"])
    # --cull-occluded: a subset of the default cloud (the points hidden behind its own surfaces dropped)
    culled = tmp_path / "culled.ply"
    assert main(["reconstruct", str(d / "scan.capture.h5"), "-o", str(culled), "--no-layout", "--cull-occluded"]) == 0
    cu = PointCloud.load(culled).xyz
    assert 0.3 * len(dense) < len(cu) < len(dense)
    assert cKDTree(dense.xyz).query(cu)[0].max() < 1e-6
    # --even 0.15: one point per 15 cm cube, fewer than the plain cloud's, each near one of the plain cloud's
    # points (the patch inputs are thinned too, so the children differ a little)
    even = tmp_path / "even.ply"
    assert main(["reconstruct", str(d / "scan.capture.h5"), "-o", str(even), "--no-layout", "--even", "0.15"]) == 0
    ev = PointCloud.load(even).xyz
    assert 50 < len(ev) < len(dense) / 3
    assert len(np.unique(np.floor(ev / 0.15).astype(np.int64), axis=0)) == len(ev)
    assert np.median(cKDTree(dense.xyz).query(ev)[0]) < 0.1
    with pytest.raises(SystemExit):
        main(["reconstruct", str(d / "scan.capture.h5"), "-o", str(even), "--even", "0"])
    # the layout stage (on with --floor-height) keeps the network's points and adds a floor: with the AR floor plane
    # given at the room's floor (z = 0), many points lie on it, inside the room
    laid = tmp_path / "layout.ply"
    assert main(["reconstruct", str(d / "scan.capture.h5"), "-o", str(laid), "--floor-height", "0"]) == 0
    assert "floor z 0.0 m (given)" in capsys.readouterr().out
    xyz = PointCloud.load(laid).xyz
    on_floor = xyz[np.abs(xyz[:, 2]) < 1e-3]
    assert len(xyz) >= len(dense) + 200 and len(on_floor) >= 200
    assert cKDTree(xyz).query(dense.xyz)[0].max() < 1e-6      # every network point is still there
    # inside the room: on this short scan's partly drawn walls a few floor points run up to ~0.3 m past them
    centre = np.median(on_floor[:, :2], 0)
    assert np.all(centre > gt[:, :2].min(0)) and np.all(centre < gt[:, :2].max(0))
    assert main(["reconstruct", str(d / "scan.capture.h5"), "-o", str(laid), "--floor-height", "0", "--no-layout"]) == 1
    assert "--floor-height is for the layout stage" in capsys.readouterr().err


def test_pack_ships_inference_settings_but_not_other_shapes(tmp_path):
    """``pack(model_options=)`` changes what inference keeps (the keep threshold), never the network."""
    import torch

    from millipcd.model import load_checkpoint
    from millipcd.weights import default_checkpoint, pack

    src = default_checkpoint()
    dst = pack(src, tmp_path / "w.pt", model_options={"keep_threshold": 0.123}, weights_version="test")
    model, shipped = load_checkpoint(dst)[0], load_checkpoint(src)[0]
    assert model.config.keep_threshold == 0.123 != shipped.config.keep_threshold
    assert all(torch.equal(a, b) for a, b in zip(model.state_dict().values(), shipped.state_dict().values()))
    with pytest.raises(ValueError, match="weights"):
        pack(src, tmp_path / "bad.pt", model_options={"up_channels": 64})


def test_the_shipped_weights_are_the_surface_far_preset():
    """The name the README and model card give the shipped architecture is the one in its checkpoint."""
    from millipcd.model import ModelConfig
    from millipcd.model.checkpoint import read_checkpoint
    from millipcd.model.network import preset
    from millipcd.weights import default_checkpoint

    shipped = ModelConfig.from_dict(read_checkpoint(default_checkpoint())["model_config"])
    assert shipped == preset("surface_far")
    assert (shipped.children, shipped.far_children, shipped.keep_threshold) == (32, 16, 0.5)


def test_coarse_points_the_network_left_unexplained_are_kept_with_support_zero():
    from millipcd.reconstruct import keep_unexplained_coarse

    wall = np.stack(np.meshgrid(np.linspace(0, 2, 21), np.linspace(0, 2, 21)), -1).reshape(-1, 2)
    fused = PointCloud(np.column_stack([np.full(len(wall), 3.0), wall]).astype(np.float32),
                       {"support": np.full(len(wall), 2, np.int32)})
    near = [[3.2, 1.0, 1.0], [2.7, 0.5, 0.5]]          # within 0.5 m of the drawn wall: explained
    far = [[1.0, -2.0, 1.0], [1.2, -2.1, 1.1]]          # a surface the network drew nothing of
    beyond = [[9.0, 0.0, 1.0]]                          # outside the network's 5 m input range
    coarse = PointCloud(np.array(near + far + beyond, np.float32), {"intensity": np.ones(5, np.float32)})
    poses = np.eye(4)[None].repeat(2, 0)
    poses[1, :3, 3] = [1.0, 0.0, 1.0]
    out, added = keep_unexplained_coarse(fused, coarse, poses, beyond=0.5, max_range=5.0)
    assert added == 2 and len(out) == len(fused) + 2
    assert np.allclose(out.xyz[-2:], far) and (out.attributes["support"][-2:] == 0).all()
    assert (out.attributes["support"][:-2] == 2).all()
    _, none = keep_unexplained_coarse(fused, PointCloud(np.array(near, np.float32)), poses, beyond=0.5)
    assert none == 0
