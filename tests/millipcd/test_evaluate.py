"""Evaluation: known answers (ground truth against itself, a shifted copy), the Table 6 report agrees with
the per-patch CSV, plots are written, the CLI works and fails in one line."""

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from millipcd.cli.main import main
from millipcd.data import toy_patch, write_manifest, write_patch
from millipcd.evaluate import METHODS, evaluate
from millipcd.metrics import score_cloud


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _dataset(root, n_test=3, n_train=0, shift=(0.0, 0.0, 0.0), points=64, toy=False):
    """Test patches whose input is the ground truth shifted by ``shift`` m (sparse: points 10 m apart on
    average, so every point's nearest neighbour is its own shifted copy); ``toy``: toy_patch inputs."""
    rng = np.random.default_rng(0)
    patches = []
    for i in range(n_train + n_test):
        if toy:
            x, gt = toy_patch(rng, points, 2 * points)
        else:
            gt = (rng.random((points, 3)) * 40.0).astype(np.float32)
            x = gt + np.asarray(shift, np.float32)
        rel = f"patches/r{i % 2}/{i:05d}.npz"
        write_patch(root / rel, x, gt)
        patches.append({"file": rel, "split": "train" if i < n_train else "test", "room": f"r{i % 2}"})
    write_manifest(root, patches, len(x), len(gt), build={"style": "A"})
    return root


def _table(report: str) -> dict:
    """The first Markdown table of the report: row label -> its three cells (separator row left out)."""
    block = next(b for b in report.split("\n\n") if b.startswith("|"))
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in block.splitlines()]
    return {r[0]: r[1:] for r in rows if not r[1].startswith("-")}


def test_ground_truth_against_itself_scores_zero(tmp_path):
    data = _dataset(tmp_path / "ds")
    res = evaluate(data, tmp_path / "rep", gallery=0, progress=False)
    assert res["patches"] == 3 and list(res["methods"]) == ["traditional", "traditional_ungated"]
    for key in ("l1_chamfer", "emd"):
        assert res["methods"]["traditional"][key]["median"] == pytest.approx(0.0, abs=1e-9)
        assert res["methods"]["traditional"][key]["p90"] == pytest.approx(0.0, abs=1e-9)
    for key in ("precision_0.1", "recall_0.1", "f_0.1", "f_0.3"):
        assert res["methods"]["traditional"][key]["median"] == 1.0
    report = (tmp_path / "rep" / "report.md").read_text()
    assert "| Traditional (ungated) |" in report and "not range-gated" in report
    assert (tmp_path / "rep" / "cdf_f_0.2.png").stat().st_size > 1000


def test_a_shifted_copy_scores_the_shift(tmp_path):
    data = _dataset(tmp_path / "ds", shift=(0.03, 0.0, -0.04))
    res = evaluate(data, tmp_path / "rep", gallery=0, progress=False)
    for key in ("l1_chamfer", "emd"):
        assert res["methods"]["traditional"][key]["median"] == pytest.approx(0.05, rel=1e-5)
    rows = list(csv.DictReader((tmp_path / "rep" / "patches.csv").open()))
    assert len(rows) == 3 and all(float(r["traditional_emd_m"]) == pytest.approx(0.05, rel=1e-5) for r in rows)
    in_two = evaluate(data, tmp_path / "rep2", gallery=0, workers=2, progress=False)
    assert in_two["methods"] == res["methods"]
    # EMD at 16 points: two independent 16-point subsamples of clouds whose points lie metres apart, so
    # the matching pairs other points than the shifted copies (EMD of metres), while L1-ChD keeps the shift
    few = evaluate(data, tmp_path / "rep3", gallery=0, progress=False, emd_points=16)
    assert few["emd_points"] == 16 and "resampled to 16 points" in (tmp_path / "rep3" / "report.md").read_text()
    assert few["methods"]["traditional"]["emd"]["median"] > 1.0
    assert few["methods"]["traditional"]["l1_chamfer"]["median"] == pytest.approx(0.05, rel=1e-5)


def test_clouds_are_resampled_to_the_ground_truth_size_for_the_emd():
    from millipcd.metrics import emd, l1_chamfer, resample_to

    gt = np.random.default_rng(1).random((50, 3)) * 40
    # Chamfer of the 25 points as they are; the EMD tops them up to 50 by repeating some (seed + 1)
    s = score_cloud(gt[:25], gt, seed=0)
    assert s["l1_chamfer"] == pytest.approx(l1_chamfer(gt[:25], gt)) and s["l1_chamfer"] > 0
    assert s["emd"] == pytest.approx(emd(gt, resample_to(gt[:25], 50, 1)))
    same = score_cloud(gt[::-1], gt, seed=0)
    assert (same["l1_chamfer"], same["emd"]) == (0.0, pytest.approx(0.0, abs=1e-12)) and same["f_0.1"] == 1.0
    assert (s["precision_0.1"], s["recall_0.1"], s["points"]) == (1.0, 0.5, 25)   # half the gt is missing
    empty = score_cloud(np.zeros((0, 3)), gt, seed=0)
    assert np.isnan(empty["l1_chamfer"]) and empty["f_0.2"] == 0.0 and empty["points"] == 0


def test_patches_and_scans_share_one_metric_protocol(tmp_path):
    """evaluate's per-patch rows and the scan-level cloud_metrics are both millipcd.metrics.score_cloud:
    the same numbers for the same pair (cloud_metrics rounds them to 4 decimals, None for no distance)."""
    from millipcd.data import PatchDataset
    from millipcd.metrics import cloud_metrics, score_cloud

    data = _dataset(tmp_path / "ds", shift=(0.03, 0.0, -0.04))
    res = evaluate(data, tmp_path / "rep", gallery=0, seed=5, progress=False)
    ds = PatchDataset(data, "test")
    for i, row in enumerate(res["per_patch"]):
        x, gt = ds.load(i)
        want = score_cloud(np.unique(x, axis=0), gt, seed=5 + i)
        assert row["traditional_ungated_l1_chamfer_m"] == pytest.approx(score_cloud(x, gt, seed=5 + i)["l1_chamfer"])
        assert row["traditional_l1_chamfer_m"] == want["l1_chamfer"] and row["traditional_emd_m"] == want["emd"]
        assert all(row[f"traditional_{k}"] == want[k] for k in want if k not in ("l1_chamfer", "emd"))
        scan = cloud_metrics(np.unique(x, axis=0), gt, n=len(gt), seed=5 + i)
        assert scan == {k: v if k == "points" else round(v, 4) for k, v in want.items()}
    assert cloud_metrics(np.zeros((0, 3)), gt)["emd"] is None


def test_methods_come_from_the_registry(tmp_path):
    """No model is a special case of the protocol: each learned method is a registry entry."""
    from millipcd.evaluate import LABELS, LEARNED, METHODS

    assert METHODS == ("traditional", "deeppoint", "millipcd", "millipcd_local")
    assert LEARNED["millipcd"].reads_intensity and not LEARNED["deeppoint"].reads_intensity
    assert LEARNED["millipcd_local"].reads_intensity
    assert all(LABELS[m] for m in METHODS)
    with pytest.raises(ValueError, match="no method 'nosuch'"):
        evaluate(_dataset(tmp_path / "ds"), tmp_path / "rep", checkpoints={"nosuch": "x.pt"}, progress=False)


def test_traditional_is_gated_to_the_ground_truths_range(tmp_path):
    """A patch with stored radar positions: coarse points beyond max_range of every position are not
    Traditional's (they stay in the ungated row); precision counts what is left."""
    from millipcd.data import write_patch

    gt = np.random.default_rng(2).random((40, 3)).astype(np.float32)          # within 1 m of the origin
    far = gt[:10] + np.float32([8.0, 0, 0])                                     # 8 m out: beyond 5 m
    write_patch(tmp_path / "ds/patches/r/00000.npz", np.concatenate([gt, far]), gt,
                positions=np.zeros((3, 3)))
    write_manifest(tmp_path / "ds", [{"file": "patches/r/00000.npz", "split": "test", "room": "r"}], 50, 40,
                   build={"style": "A", "patch": {"max_range": 5.0}})
    res = evaluate(tmp_path / "ds", tmp_path / "rep", gallery=0, progress=False)
    assert res["traditional_gate_m"] == 5.0
    assert res["per_patch"][0]["traditional_ungated_precision_0.1"] == pytest.approx(0.8)   # per patch, in the JSON
    assert res["methods"]["traditional"]["precision_0.1"]["median"] == 1.0
    assert res["methods"]["traditional_ungated"]["precision_0.1"]["median"] == pytest.approx(0.8)
    assert "gated to 5 m" in (tmp_path / "rep" / "report.md").read_text()


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    """An untrained small MilliPCD (64 -> 128 points) and a one-epoch DeepPoint, on toy patches."""
    from millipcd.baselines.deeppoint import train_deeppoint
    from millipcd.model import MilliPCD, preset, save_checkpoint

    root = tmp_path_factory.mktemp("ck")
    torch.manual_seed(0)
    save_checkpoint(root / "millipcd.pt", MilliPCD(preset("small", input_points=64, output_points=128)))
    data = _dataset(root / "ds", n_test=4, n_train=2, toy=True)
    train_deeppoint(data, root / "dp", epochs=1, batch_size=2, progress=False,
                    model_options=dict(encoder=(16, 32), decoder=(32,), disc_encoder=(16,), disc_head=(8,)))
    return data, root / "millipcd.pt", root / "dp" / "last.pt"


def test_report_has_the_table6_layout_and_the_csv_numbers(checkpoints, tmp_path):
    data, ck, dp = checkpoints
    res = evaluate(data, tmp_path / "rep", ck, dp, gallery=2, progress=False)
    out = tmp_path / "rep"
    rows = list(csv.DictReader((out / "patches.csv").open()))
    assert len(rows) == res["patches"] == 4
    table = _table((out / "report.md").read_text())
    assert list(table) == ["Metric [m]", "Median L1-ChD", "Median EMD", "90th percentile L1-ChD",
                           "90th percentile EMD"]
    assert table["Metric [m]"] == ["Traditional", "DeepPoint", "MilliPCD"]
    for label, stat, key in (("Median L1-ChD", np.median, "l1_chamfer"), ("Median EMD", np.median, "emd"),
                             ("90th percentile L1-ChD", lambda v: np.percentile(v, 90), "l1_chamfer"),
                             ("90th percentile EMD", lambda v: np.percentile(v, 90), "emd")):
        for cell, m in zip(table[label], METHODS[:3]):
            assert float(cell) == pytest.approx(stat([float(r[f"{m}_{key}_m"]) for r in rows]), abs=5e-4)
    ratio = res["ratios"]["millipcd_over_traditional_median_l1_chamfer"]
    assert ratio == pytest.approx(res["methods"]["millipcd"]["l1_chamfer"]["median"]
                                  / res["methods"]["traditional"]["l1_chamfer"]["median"])
    assert f"{ratio:.2f} (paper: 0.56)" in (out / "report.md").read_text()
    for png in ("cdf_l1_chamfer.png", "cdf_emd.png", "gallery.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((out / "results.json").read_text())["methods"] == res["methods"]


def test_cli_writes_the_report_and_fails_in_one_line(checkpoints, tmp_path, capsys):
    data, ck, _ = checkpoints
    assert main(["evaluate", "--data", str(data), "--checkpoint", str(ck), "-o", str(tmp_path / "rep"),
                 "--gallery", "1", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "| Median L1-ChD |" in out
    assert (tmp_path / "rep" / "report.md").exists()
    assert "—" in (tmp_path / "rep" / "report.md").read_text()          # no DeepPoint column values
    assert main(["evaluate", "--data", str(data), "--checkpoint", str(ck), "-o", str(tmp_path / "r2"),
                 "--split", "val", "--quiet"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "dataset.json: no patches in split 'val'" in err
    assert main(["evaluate", "--data", str(tmp_path / "nowhere"), "--checkpoint", str(ck), "-o",
                 str(tmp_path / "r3"), "--quiet"]) == 1
    assert "nowhere/dataset.json: no dataset manifest" in capsys.readouterr().err


def _toy_build(out, build, workers=1, progress=True):
    """Stands in for ``build_dataset``: toy patches in the layout of a simulated build."""
    import millipcd.workflows.dataset as wd

    rng = np.random.default_rng([len(build.style), build.patch.poses])
    patches = []
    for i in range(build.rooms):
        split = wd.split_of(i, build.split)
        for k in range(build.patches_per_room):
            x, gt = toy_patch(rng, build.patch.input_points, build.patch.output_points)
            rel = f"patches/{wd.room_name(i)}/{k:05d}.npz"
            write_patch(out / rel, x, gt)
            patches.append({"file": rel, "split": split, "room": wd.room_name(i)})
        (out / "patches" / wd.room_name(i) / "done.json").write_text("{}")
    for sub in ("rooms", "captures"):
        (out / sub).mkdir(exist_ok=True)
    (out / "build.json").write_text(json.dumps(build.to_dict()))
    counts = {s: sum(p["split"] == s for p in patches) for s in ("train", "val", "test")}
    write_manifest(out, patches, build.patch.input_points, build.patch.output_points, build=build.to_dict(),
                   counts=counts, rooms=[{"room": wd.room_name(i)} for i in range(build.rooms)])
    return {"_errors": [], "counts": counts}


def test_study_writes_both_tables_and_resumes_by_skipping(tmp_path, monkeypatch):
    """The study's plumbing on toy rooms (the simulator is replaced by toy patches): both tables in
    summary.md, per-step times, and a second run that skips every step."""
    import millipcd.workflows.dataset as wd
    from millipcd.workflows.study import StudyConfig, run_study

    monkeypatch.setattr(wd, "build_dataset", _toy_build)
    cfg = StudyConfig(rooms_a=3, rooms_b=1, split_a=(1, 1, 1), patches_per_room=2, input_points=64,
                      output_points=128, epochs=1, epochs_deeppoint=1, epochs_local=1, batch_size=2, val_every=1, gallery=0,
                      workers=1)
    steps = run_study(tmp_path / "st", cfg, command="millipcd study -o st", progress=False)
    assert not any(v["skipped"] for k, v in steps.items() if not k.startswith("_"))
    summary = (tmp_path / "st" / "summary.md").read_text()
    assert summary.count("| Median L1-ChD |") == 2 and "unseen building" in summary.lower()
    assert "| train_millipcd |" in summary and "`millipcd study -o st`" in summary
    b = json.loads((tmp_path / "st" / "eval_B" / "results.json").read_text())
    assert b["patches"] == 2 and set(b["methods"]) == set(METHODS) | {"traditional_ungated"}
    # the shipped decoder beside the paper's: its own run (the local decoder), scored in both evaluations
    local = torch.load(tmp_path / "st" / "run_millipcd_local" / "best.pt", weights_only=False)
    assert local["model_config"]["children"] == 32 and local["model_config"]["far_children"] == 16
    assert local["train_config"]["preset"] == "surface_far" and local["train_config"]["lr"] == 1e-3
    for key in ("A", "B"):
        r = json.loads((tmp_path / "st" / f"eval_{key}" / "results.json").read_text())
        assert Path(r["checkpoints"]["millipcd_local"]) == tmp_path / "st" / "run_millipcd_local" / "best.pt"
        rows = r["per_patch"]
        assert r["methods"]["millipcd_local"]["f_0.2"]["median"] == pytest.approx(
            np.median([row["millipcd_local_f_0.2"] for row in rows]))
        assert all(0 <= row["millipcd_local_f_0.2"] <= 1 for row in rows)
    assert summary.count("| Metric [m] | Traditional | DeepPoint | MilliPCD | MilliPCD local |") == 2
    rows = [line for line in summary.splitlines() if line.startswith("| MilliPCD local |")]
    assert len(rows) == 3          # the headline table and both P/R/F tables, every cell a number
    assert all(float(c) >= 0 for line in rows for c in line.strip("|").split("|")[1:])
    assert "Unseen building, MilliPCD local: median L1-ChD on B / on A" in summary
    again = run_study(tmp_path / "st", cfg, progress=False)
    assert all(v["skipped"] for k, v in again.items() if not k.startswith("_"))
    assert again["train_millipcd"]["wall_s"] == steps["train_millipcd"]["wall_s"]
    longer = run_study(tmp_path / "st", dataclasses.replace(cfg, epochs=2, epochs_deeppoint=2,
                                                             ablations=("no_score",)), progress=False)
    assert [longer[k]["skipped"] for k in ("dataset_A", "train_millipcd", "train_deeppoint")] == [True, False, False]
    assert longer["train_millipcd"]["epoch"] == longer["train_deeppoint"]["epoch"] == 2
    ablated = torch.load(tmp_path / "st" / "run_millipcd_no_score" / "best.pt", weights_only=True)
    assert ablated["model_config"]["use_score"] is False
    assert "| no_score |" in (tmp_path / "st" / "summary.md").read_text()
    with pytest.raises(ValueError, match="other settings"):
        run_study(tmp_path / "st", StudyConfig(rooms_a=3, rooms_b=1, split_a=(1, 1, 1), poses=10), progress=False)
    with pytest.raises(ValueError, match="give no test room"):
        run_study(tmp_path / "st2", StudyConfig(rooms_a=2), progress=False)


def test_study_ablations_that_recut_A_train_on_their_own_data_and_test_where_they_should(tmp_path, monkeypatch):
    """An output-size variant trains on A re-cut with that many ground-truth points and is scored on A-test;
    a poses variant trains and is scored on its own (longer, fewer) patches; the summary lists both."""
    import millipcd.workflows.dataset as wd
    import millipcd.workflows.study as ws

    monkeypatch.setattr(wd, "build_dataset", _toy_build)
    monkeypatch.setitem(ws.ABLATIONS, "outputs_256", ws.Ablation(patch={"output_points": 256}))
    monkeypatch.setitem(ws.ABLATIONS, "poses_500", ws.Ablation(patch={"poses": 500}, test_on="own"))
    cfg = ws.StudyConfig(rooms_a=3, rooms_b=1, split_a=(1, 1, 1), patches_per_room=2, input_points=64,
                         output_points=128, epochs=1, epochs_deeppoint=1, epochs_local=1, batch_size=2, val_every=1, gallery=0,
                         workers=1, ablations=("outputs_256", "poses_500", "near_only"))
    steps = ws.run_study(tmp_path / "st", cfg, progress=False)
    st = tmp_path / "st"
    assert not steps["dataset_A_outputs_256"]["skipped"] and "dataset_A_no_score" not in steps
    out256 = json.loads((st / "data_A_outputs_256" / "dataset.json").read_text())
    assert out256["output_points"] == 256 and out256["counts"] == {"train": 2, "val": 2, "test": 2}
    ck = torch.load(st / "run_millipcd_outputs_256" / "best.pt", weights_only=True)
    assert ck["model_config"]["output_points"] == 256
    r256 = json.loads((st / "eval_A_outputs_256" / "results.json").read_text())
    assert Path(r256["data_dir"]) == st / "data_A" and r256["output_points"] == 128
    p500 = json.loads((st / "data_A_poses_500" / "dataset.json").read_text())
    assert p500["build"]["patch"]["poses"] == 500 and p500["counts"]["train"] == 1          # 500-frame captures: one patch a room
    r500 = json.loads((st / "eval_A_poses_500" / "results.json").read_text())
    assert Path(r500["data_dir"]) == st / "data_A_poses_500" and r500["patches"] == 1
    # a variant of the shipped decoder: its preset and lr with the one model option changed, scored on A-test
    near = torch.load(st / "run_millipcd_local_near_only" / "best.pt", weights_only=False)
    assert (near["model_config"]["children"], near["model_config"]["far_children"]) == (32, 0)
    assert near["train_config"]["preset"] == "surface_far" and near["train_config"]["lr"] == 1e-3
    r_near = json.loads((st / "eval_A_near_only" / "results.json").read_text())
    assert {m for m, c in r_near["checkpoints"].items() if c} == {"millipcd_local"} and Path(r_near["data_dir"]) == st / "data_A"
    summary = (st / "summary.md").read_text()
    assert "| outputs_256 | 2 | 2 |" in summary and "| poses_500 | 1 | 1 |" in summary
    assert "| main (exp score) | 2 | 2 |" in summary
    local = summary[summary.index("MilliPCD local:\n"):]
    assert "| main (far children, intensity, static graph) | 2 | 2 |" in local and "| near_only | 2 | 2 |" in local
    f_near = r_near["methods"]["millipcd_local"]["f_0.2"]["median"]
    assert f"| {f_near:.3f} |" in local.split("| near_only |")[1].splitlines()[0]
    # the variants scored on A-test are compared with the main model patch by patch; the poses one is not
    record = ws.study_record(st, cfg, steps)
    main = {row["file"]: row["millipcd_local_f_0.2"]
            for row in json.loads((st / "eval_A" / "results.json").read_text())["per_patch"]}
    d = [row["millipcd_local_f_0.2"] - main[row["file"]] for row in r_near["per_patch"]]
    assert record["ablations"]["near_only"]["f_0.2_minus_main"] == {
        "mean": pytest.approx(np.mean(d)), "higher_on": sum(x > 0 for x in d), "patches": 2}
    assert "f_0.2_minus_main" not in record["ablations"]["poses_500"]
    again = ws.run_study(st, cfg, progress=False)
    assert all(v["skipped"] for k, v in again.items() if not k.startswith("_"))


def _toy_split_dataset(out, splits, seed=0):
    rng = np.random.default_rng(seed)
    patches = []
    for i, split in enumerate(splits):
        x, gt = toy_patch(rng, 64, 128)
        write_patch(out / f"patches/r{i}.npz", x, gt)
        patches.append({"file": f"patches/r{i}.npz", "split": split, "room": f"r{i}"})
    counts = {s: sum(p["split"] == s for p in patches) for s in ("train", "val", "test")}
    write_manifest(out, patches, 64, 128, counts=counts,
                   build={"style": "A", "rooms": len(splits), "seed": seed, "patch": {"poses": 9, "max_range": 5.0}})


def test_study_on_given_datasets_builds_nothing_and_says_what_it_used(tmp_path):
    from millipcd.workflows.study import StudyConfig, run_study

    _toy_split_dataset(tmp_path / "A", ["train", "train", "val", "test"])
    _toy_split_dataset(tmp_path / "B", ["test", "test"], seed=1)
    cfg = StudyConfig(data_a=str(tmp_path / "A"), data_b=str(tmp_path / "B"), rooms_a=1, rooms_b=0, epochs=1,
                      epochs_deeppoint=1, epochs_local=1, batch_size=2, val_every=1, gallery=0, workers=1, lr=3e-4)
    steps = run_study(tmp_path / "st", cfg, progress=False)
    assert steps["dataset_A"]["skipped"] and steps["dataset_B"]["skipped"]
    assert not (tmp_path / "st" / "data_A").exists() and not (tmp_path / "st" / "data_B").exists()
    summary = (tmp_path / "st" / "summary.md").read_text()
    assert f"`{tmp_path / 'A'}`: 4 style-A rooms" in summary and "lr 0.0003" in summary
    assert json.loads((tmp_path / "st" / "eval_B" / "results.json").read_text())["patches"] == 2
    assert "| dataset_A | given |" in summary
    ckpt = torch.load(tmp_path / "st" / "run_millipcd" / "last.pt", weights_only=False)
    assert ckpt["train_config"]["lr"] == 3e-4
    # dataset sizes do not matter for given datasets; the training settings do
    again = run_study(tmp_path / "st", dataclasses.replace(cfg, rooms_a=40, poses=500, stride=None), progress=False)
    assert again["train_millipcd"]["skipped"]
    with pytest.raises(ValueError, match="other settings"):
        run_study(tmp_path / "st", dataclasses.replace(cfg, lr=1e-3), progress=False)
    with pytest.raises(ValueError, match=r"B2.dataset.json: no test patches"):
        _toy_split_dataset(tmp_path / "B2", ["train"])
        run_study(tmp_path / "st3", dataclasses.replace(cfg, data_b=str(tmp_path / "B2")), progress=False)
