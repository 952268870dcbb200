"""Where the real grid scan's dense points miss the depth image, and what inference settings do about it.

On ``iwr6843isk_sar_grid_zhuoming34`` (``docs/real_grid_scan.md``) the network's cloud is scored against the
ZED depth image (P/R/F at 0.2 m, ``hw grid-scan``'s metrics). This benchmark takes the network's input as
``hw grid-scan`` does (``millipcd.workflows.real_grid.network_capture``: vertically adjacent positions stacked),
reconstructs it at ``reconstruct``'s defaults and sorts every false point (more than 0.2 m from any depth point)
by where it lies against the surface the camera sees in its direction (the nearest depth point of the raw image
within the same 1 deg x 1 deg azimuth/elevation cell): **in front** of it (more than 0.2 m nearer: free space),
**behind** it (more than 0.2 m further: where the camera cannot see), or in a direction with **no depth**;
separately, below the floor (more than 0.1 m under the depth image's 1st-percentile height) and at the edges
of the view (|azimuth| > 35 deg or |elevation| > 20 deg). Precision by range, azimuth and elevation, and recall
by part of the depth image, tell where. Then it reruns the reconstruction with cheap inference changes (the keep
threshold, the coarse points kept by the fusion, the imaging's detection thresholds, the patch length) and
reports P/R/F of each: what they do to the real recording. The simulated held-out side of any such change is
``benchmarks/heldout_scans.py``'s.

    nice -n 10 .venv/bin/python benchmarks/real_grid_errors.py --out runs/grid_errors [--capture scan.capture.h5]
        [--checkpoint W ...]  # the first is the one the inference settings are tried on (default: shipped)
        [--sim-capture OUT/sim.capture.h5] [--aperture-cloud OUT/coarse.ply]   # hw grid-scan's, scored alike

Prints tables and ends with one JSON line. Deterministic given ``--seed``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402
from finetune_real_grid import cloud_scores, dense  # noqa: E402  (one reconstruct and one score of the real grid)
from millipcd.radar import spherical  # noqa: E402

CELL_DEG = 1.0
EDGE_DEG = (35.0, 20.0)     # |azimuth|, |elevation| beyond which a point is "at the edge" of the +-40 x +-25 view


class DepthView:
    """The depth image as the camera saw it: its nearest surface per 1 deg cell, the floor height, the scored
    cloud (``hw grid-scan``'s depth.ply: ``raw`` [M, 3] cropped to the view, one point per 2 cm) and a KD-tree of
    it. ``raw``: the depth image's points in the radar frame [m]."""

    @classmethod
    def of_recording(cls, recording: Path) -> "DepthView":
        from millipcd.workflows.real_grid import depth_points

        return cls(depth_points(recording)[0])

    def __init__(self, raw: np.ndarray):
        from scipy.spatial import cKDTree

        from millipcd.workflows.real_grid import crop, voxel_downsample

        raw = np.asarray(raw, np.float64)
        self.cloud = voxel_downsample(crop(raw))
        self.tree = cKDTree(self.cloud)
        self.floor_z = float(np.percentile(raw[:, 2], 1))
        r, a, e = spherical(raw)
        self.a0, self.e0 = -45, -30
        self.nearest = np.full((91, 61), np.inf)
        ia, ie = self._cells(a, e)
        np.minimum.at(self.nearest, (ia, ie), r)

    def _cells(self, a, e):
        return (np.clip(np.round(a / CELL_DEG).astype(int) - self.a0, 0, 90),
                np.clip(np.round(e / CELL_DEG).astype(int) - self.e0, 0, 60))

    def classify(self, p: np.ndarray) -> dict:
        """Where the false points of cropped cloud ``p`` [N, 3] lie (counts), and P by range/azimuth/elevation."""
        d, _ = self.tree.query(p)
        false = d > 0.2
        r, a, e = spherical(p)
        rd = self.nearest[self._cells(a, e)]
        none = ~np.isfinite(rd)
        behind, front = ~none & (r > rd + 0.2), ~none & (r < rd - 0.2)
        out = {"points": int(len(p)), "false": int(false.sum()),
               "false_behind_surface": int((false & behind).sum()), "false_in_front": int((false & front).sum()),
               "false_no_depth_that_way": int((false & none).sum()),
               "false_below_floor": int((false & (p[:, 2] < self.floor_z - 0.1)).sum()),
               "false_at_edge": int((false & ((np.abs(a) > EDGE_DEG[0]) | (np.abs(e) > EDGE_DEG[1]))).sum())}
        if (false & behind).any():
            out["behind_by_m_quartiles"] = [round(float(q), 2) for q in np.percentile((r - rd)[false & behind],
                                                                                     [25, 50, 75])]

        def by(values, edges):
            rows = []
            for lo, hi in zip(edges[:-1], edges[1:]):
                m = (values >= lo) & (values < hi)
                rows.append([lo, hi, int(m.sum()), round(float(1 - false[m].mean()), 2) if m.any() else None])
            return rows
        out["by_range"] = by(r, [0.5, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0])
        out["by_azimuth"] = by(a, list(range(-40, 41, 10)))
        out["by_elevation"] = by(e, [-25, -15, -5, 5, 15, 25])
        return out

    def regions(self) -> dict:
        """Boolean masks over the scored depth cloud: its parts, as the camera picture shows them."""
        r, a, _ = spherical(self.cloud)
        floor = self.cloud[:, 2] < self.floor_z + 0.1
        parts = {"floor (lowest 10 cm)": floor,
                 "left, azimuth > +10 deg (cabinet, drawers, partition)": ~floor & (a > 10),
                 "centre |azimuth| <= 10 deg, < 2.2 m (the chair)": ~floor & (np.abs(a) <= 10) & (r < 2.2),
                 "azimuth <= +10 deg, >= 2.2 m (desks, wall, TV)": ~floor & (a <= 10) & (r >= 2.2)}
        rest = ~np.any(np.stack(list(parts.values())), axis=0)
        return {**parts, "the rest": rest}

    def recall_by_region(self, p: np.ndarray) -> dict:
        from scipy.spatial import cKDTree

        hit = cKDTree(p).query(self.cloud)[0] <= 0.2 if len(p) else np.zeros(len(self.cloud), bool)
        return {k: [int(m.sum()), round(float(hit[m].mean()), 2)] for k, m in self.regions().items()}


def weights_name(checkpoint: Path) -> str:
    """The weights' version (the packed ``weights_version``) or the file's name."""
    from millipcd.model.checkpoint import read_checkpoint

    return str(read_checkpoint(checkpoint).get("weights_version") or Path(checkpoint).name)


def scores(p: np.ndarray, depth: np.ndarray) -> dict:
    """:func:`finetune_real_grid.cloud_scores`, to 3 decimals."""
    return {k: v if k == "points" or v is None else round(v, 3) for k, v in cloud_scores(p, depth).items()}


def mirror_test(view: DepthView, p: np.ndarray, seed: int) -> dict:
    """Are the false points of ``p`` [N, 3] left of +10 deg mirror images in a vertical plane y = c (the left
    cabinet's face)? The share of them within 0.2 m of the depth cloud once mirrored, per c, against the share
    after random shifts of 1-2 m to the right (the control)."""
    d, _ = view.tree.query(p)
    ghosts = p[(spherical(p)[1] > 10) & (d > 0.2)]
    if not len(ghosts):
        return {"points": 0}
    mirrored = {}
    for c in (0.5, 0.6, 0.7, 0.8, 0.9, 1.0):
        q = ghosts.copy()
        q[:, 1] = 2 * c - q[:, 1]
        mirrored[f"{c:g}"] = round(float((view.tree.query(q)[0] <= 0.2).mean()), 2)
    rng = np.random.default_rng(seed)
    control = [round(float((view.tree.query(ghosts - [0.0, rng.uniform(1, 2), 0.0])[0] <= 0.2).mean()), 2)
               for _ in range(5)]
    return {"points": int(len(ghosts)), "within_0.2_mirrored_at_y": mirrored, "within_0.2_shifted": control}


def run(out: Path, capture: Path | None, recording: Path, checkpoints: list, seed: int,
        sim_capture: Path | None = None, aperture_cloud: Path | None = None) -> dict:
    from millipcd.capture import Capture
    from millipcd.imaging import image_capture
    from millipcd.imaging.grid import ImagingConfig
    from millipcd.workflows.real_grid import crop, network_capture

    out.mkdir(parents=True, exist_ok=True)
    if capture is None:
        from millipcd.cli.main import main as cli

        capture = out / "scan.capture.h5"
        if not capture.is_file() and cli(["hw", "import-grid", str(recording / "sardata"), "-o", str(capture)]):
            raise SystemExit(f"hw import-grid {recording / 'sardata'} failed")
    rows, how = network_capture(capture, out / "rows.capture.h5")
    view = DepthView.of_recording(recording)
    with Capture(rows) as cap:
        coarse = image_capture(cap, mode="frame", progress=False)
    result = {"capture": str(capture), "stacked_rows": how["stacked_rows"], "depth_points": int(len(view.cloud)),
              "floor_z_m": round(view.floor_z, 3), "clouds": {}}
    result["clouds"]["coarse (the network's input)"] = {"checkpoint": None, **scores(crop(coarse.xyz), view.cloud),
                                                        "where": view.classify(crop(coarse.xyz)),
                                                        "recall_by_region": view.recall_by_region(crop(coarse.xyz))}
    result["mirror_test"] = mirror_test(view, crop(coarse.xyz), seed)
    if aperture_cloud is not None:
        # hw grid-scan's coarse.ply: the coherent image over all 192 positions (its angular resolution ~5 x 2 deg)
        from millipcd.pointcloud import PointCloud

        p = crop(PointCloud.load(aperture_cloud).xyz)
        result["clouds"]["aperture image (coarse.ply)"] = {"checkpoint": None, **scores(p, view.cloud),
                                                            "where": view.classify(p),
                                                            "recall_by_region": view.recall_by_region(p)}
    if sim_capture is not None:
        # the office simulated along the same grid (hw grid-scan's sim.capture.h5), imaged the same way and scored
        # against the real depth image: does the simulator return where the real radar does?
        from millipcd.workflows.real_grid import voxel_downsample

        sim_rows, _ = network_capture(sim_capture, out / "sim_rows.capture.h5")
        with Capture(sim_rows) as cap:
            sim_coarse = image_capture(cap, mode="frame", progress=False)
            sim_gt = voxel_downsample(crop(cap.ground_truth))
        p = crop(sim_coarse.xyz)
        result["clouds"]["coarse, simulated office"] = {"checkpoint": None, "capture": str(sim_capture),
                                                        **scores(p, view.cloud), "where": view.classify(p),
                                                        "recall_by_region": view.recall_by_region(p)}
        # the patch length on the simulated side: the office's own ground truth, the first checkpoint
        sim_dense = {label: crop(dense(checkpoints[0], sim_rows, sim_coarse, seed, poses=poses))
                     for label, poses in (("defaults", None), ("patches of 16 frames", 16))}
        result["sim_office_vs_its_ground_truth"] = {k: scores(v, sim_gt) for k, v in sim_dense.items()}
        result["sim_office_dense_vs_real_depth"] = scores(sim_dense["defaults"], view.cloud)
    default_dense = {}
    for ck in checkpoints:
        p = default_dense[ck] = crop(dense(ck, rows, coarse, seed))
        result["clouds"][f"dense, weights {weights_name(ck)}"] = {"checkpoint": str(ck), **scores(p, view.cloud),
                                                 "where": view.classify(p), "recall_by_region": view.recall_by_region(p)}
    # cheap inference changes, on the first checkpoint
    ck, variants = checkpoints[0], {}
    variants["defaults"] = scores(default_dense[ck], view.cloud)
    for t in (0.6, 0.7, 0.8):
        variants[f"keep threshold {t}"] = scores(crop(dense(ck, rows, coarse, seed, threshold=t)), view.cloud)
    from millipcd.reconstruct import CullConfig

    variants["--cull-occluded (points hidden behind the cloud's own surfaces dropped)"] = scores(
        crop(dense(ck, rows, coarse, seed, cull=CullConfig())), view.cloud)
    variants["--network-only (no coarse points kept)"] = scores(
        crop(dense(ck, rows, coarse, seed, keep_coarse_beyond=None)), view.cloud)
    for label, cfg in (("imaging snr_db 18 (default 12)", ImagingConfig(snr_db=18.0)),
                       ("imaging dynamic_range_db 15 (default 20)", ImagingConfig(dynamic_range_db=15.0))):
        with Capture(rows) as cap:
            c = image_capture(cap, mode="frame", config=cfg, progress=False)
        variants[label] = scores(crop(dense(ck, rows, c, seed)), view.cloud)
    variants["patches of 16 frames (default: the checkpoint's 250, one patch)"] = scores(
        crop(dense(ck, rows, coarse, seed, poses=16)), view.cloud)
    # not a setting: what removing the left sector would give, to size that region's share
    p = default_dense[ck]
    variants["oracle: defaults without azimuth > +10 deg"] = scores(p[spherical(p)[1] <= 10], view.cloud)
    result["inference_variants"] = {"checkpoint": str(ck), "rows": variants}
    return result


def tables(result: dict) -> str:
    lines = ["| cloud | points | P / R / F@0.2 | false: behind the surface / in front / no depth | below floor | "
             "at the edge | behind by (quartiles) [m] |", "|---|---:|---|---|---:|---:|---|"]
    for name, c in result["clouds"].items():
        w = c["where"]
        lines.append(f"| {name} | {c['points']} | {c['precision']:.2f} / {c['recall']:.2f} / {c['f']:.3f} | "
                     f"{w['false_behind_surface']} / {w['false_in_front']} / {w['false_no_depth_that_way']} of "
                     f"{w['false']} | {w['false_below_floor']} | {w['false_at_edge']} | "
                     f"{w.get('behind_by_m_quartiles', '-')} |")
    for key, label in (("by_range", "range [m]"), ("by_azimuth", "azimuth [deg]"), ("by_elevation", "elevation [deg]")):
        names = list(result["clouds"])
        bins = result["clouds"][names[0]]["where"][key]
        lines += ["", f"| {label} | " + " | ".join(f"{b[0]:g}..{b[1]:g}" for b in bins) + " |",
                  "|---|" + "---:|" * len(bins)]
        for name in names:
            row = result["clouds"][name]["where"][key]
            lines.append(f"| {name}: points (P) | " + " | ".join(
                f"{b[2]} ({'-' if b[3] is None else f'{b[3]:.2f}'})" for b in row) + " |")
    regions = list(next(iter(result["clouds"].values()))["recall_by_region"])
    lines += ["", "| recall@0.2 of the depth image's | " + " | ".join(regions) + " |", "|---|" + "---:|" * len(regions)]
    for name, c in result["clouds"].items():
        lines.append(f"| {name} | " + " | ".join(f"{c['recall_by_region'][k][1]:.2f} ({c['recall_by_region'][k][0]})"
                                                  for k in regions) + " |")
    v = result["inference_variants"]
    lines += ["", f"| inference setting (weights {weights_name(v['checkpoint'])}) | points | P@0.2 | R@0.2 | F@0.2 | L1-ChD [m] |",
              "|---|---:|---:|---:|---:|---:|"]
    for name, s in v["rows"].items():
        chd = "-" if s["l1_chamfer"] is None else f"{s['l1_chamfer']:.3f}"
        lines.append(f"| {name} | {s['points']} | {s['precision']:.2f} | {s['recall']:.2f} | {s['f']:.3f} | {chd} |")
    if "sim_office_vs_its_ground_truth" in result:
        lines += ["", "| simulated office, against its own ground truth | points | P@0.2 | R@0.2 | F@0.2 | L1-ChD [m] |",
                  "|---|---:|---:|---:|---:|---:|"]
        for name, x in result["sim_office_vs_its_ground_truth"].items():
            lines.append(f"| {name} | {x['points']} | {x['precision']:.2f} | {x['recall']:.2f} | {x['f']:.3f} | "
                         f"{x['l1_chamfer']:.3f} |")
        x = result["sim_office_dense_vs_real_depth"]
        lines.append(f"| defaults, against the real depth image | {x['points']} | {x['precision']:.2f} | "
                     f"{x['recall']:.2f} | {x['f']:.3f} | {x['l1_chamfer']:.3f} |")
    m = result["mirror_test"]
    if m["points"]:
        lines += ["", f"mirror test, {m['points']} false input points left of +10 deg: within 0.2 m of the depth "
                  f"image once mirrored in y = c: {m['within_0.2_mirrored_at_y']}; after random shifts: "
                  f"{m['within_0.2_shifted']}"]
    return "\n".join(lines)


def main(argv=None) -> int:
    from millipcd.weights import default_checkpoint
    from millipcd.workflows.real_grid import default_recording

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="work folder")
    ap.add_argument("--recording", type=Path, default=default_recording(), help="the grid recording folder")
    ap.add_argument("--capture", type=Path, help="an existing `hw import-grid` capture of it (default: import)")
    ap.add_argument("--checkpoint", type=Path, action="append", help="weights (repeatable; default: the shipped)")
    ap.add_argument("--sim-capture", type=Path, help="hw grid-scan's sim.capture.h5: its coarse cloud scored the same "
                    "way against the real depth image")
    ap.add_argument("--aperture-cloud", type=Path, help="hw grid-scan's coarse.ply (the aperture image), scored "
                    "the same way")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if not (args.recording / "depth" / "depth000001.mat").is_file():
        ap.error(f"{args.recording}: no depth/depth000001.mat (pass --recording)")
    for path in (args.capture, args.sim_capture, args.aperture_cloud):
        if path is not None and not path.is_file():
            ap.error(f"{path}: no such capture")
    result = run(args.out, args.capture, args.recording, args.checkpoint or [default_checkpoint()], args.seed,
                 args.sim_capture, args.aperture_cloud)
    print(tables(result))
    m = machine()
    print("machine:", json.dumps(m))
    print(json.dumps({"benchmark": "real_grid_errors", "machine": m, **result}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
