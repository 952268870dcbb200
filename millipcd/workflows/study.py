"""``millipcd study``: the paper's comparison (Table 6, Fig. 6) and its unseen-building experiment
(Section 6.2.3, Fig. 10) on simulated rooms, in one resumable command.

Steps, each skipped when its output is complete (so an interrupted study picks up where it stopped)::

    data_A/      style-A rooms, split train:val:test (default 8:1:1)     millipcd.workflows.dataset
    data_B/      style-B rooms, all test                                 (a room is done iff its done.json exists)
    run_millipcd/  MilliPCD, small preset                               millipcd.train (resumed from last.pt)
    run_deeppoint/ DeepPoint                                            millipcd.baselines.deeppoint
    eval_A/      all three methods on A's test rooms                     millipcd.evaluate (redone when a
    eval_B/      all three methods on every B room (unseen building)     checkpoint is newer than the report)
    run_millipcd_V/, eval_A_V/   optional ablations V in ABLATIONS (no score predictor, other score targets)
    summary.md   both Table 6 tables, the paper's bars, time per step; steps.json holds the timings
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

# Default sizes: about 2-3 hours on a 2-core CPU (see the report for the measured step times).
@dataclass(frozen=True)
class StudyConfig:
    rooms_a: int = 30
    rooms_b: int = 5
    split_a: tuple = (8, 1, 1)
    poses: int = 250
    patches_per_room: int = 4
    loops: int = 2                 # chirp loops per simulated frame
    rays: int = 5000               # rays per traced pose
    input_points: int = 1024
    output_points: int = 2048
    epochs: int = 100              # MilliPCD (small preset)
    epochs_deeppoint: int = 100
    batch_size: int = 8
    val_every: int = 5
    workers: int = 2               # processes for dataset building and for the exact EMD
    seed: int = 0
    device: str = "cpu"
    ablations: tuple = ()          # MilliPCD variants also trained and evaluated on A-test (ABLATIONS)
    gallery: int = 4               # patches in each report's gallery.png
    lr: float = 1e-4               # MilliPCD's Adam learning rate (the paper's 1e-4 is for 700 epochs)
    data_a: str | None = None      # an existing style-A patch dataset (millipcd dataset build) instead of data_A/
    data_b: str | None = None      # an existing unseen-building dataset instead of data_B/


# Ablations that reuse dataset A (paper Fig. 12 and Table 9): millipcd.train options of each variant.
ABLATIONS = {"no_score": {"use_score": False}, "fractional": {"score_target": "fractional"},
             "normalised": {"score_target": "normalised"}}


def _build_config(cfg: StudyConfig, style: str):
    from millipcd.patches import PatchConfig
    from millipcd.workflows.dataset import BuildConfig

    return BuildConfig(style=style, rooms=cfg.rooms_a if style == "A" else cfg.rooms_b, seed=cfg.seed,
                       patch=PatchConfig(poses=cfg.poses, input_points=cfg.input_points,
                                         output_points=cfg.output_points),
                       patches_per_room=cfg.patches_per_room, split=cfg.split_a if style == "A" else (0, 0, 1),
                       sim={"num_loops": cfg.loops, "trace": {"rays": cfg.rays}})


def _check(cfg: StudyConfig) -> None:
    from millipcd.data import read_manifest
    from millipcd.workflows.dataset import split_of

    if cfg.data_a is None:
        splits = [split_of(i, cfg.split_a) for i in range(cfg.rooms_a)]
        for s in ("train", "test"):
            if s not in splits:
                raise ValueError(f"study: {cfg.rooms_a} style-A rooms with split "
                                 f"{':'.join(map(str, cfg.split_a))} give no {s} room (add rooms or change --split-a)")
    if cfg.rooms_b < 1 and cfg.data_b is None:
        raise ValueError("study: --rooms-b must be at least 1")
    for key, need in (("data_a", ("train", "test")), ("data_b", ("test",))):
        if getattr(cfg, key) is not None:
            path = Path(getattr(cfg, key))
            splits = {p["split"] for p in read_manifest(path)["patches"]}
            for s in need:
                if s not in splits:
                    raise ValueError(f"{path / 'dataset.json'}: no {s} patches (--{key.replace('_', '-')} needs "
                                     f"{' and '.join(need)})")
    unknown = set(cfg.ablations) - set(ABLATIONS)
    if unknown:
        raise ValueError(f"study: unknown ablations {sorted(unknown)} (choose from {list(ABLATIONS)})")


def _dataset_step(out: Path, cfg: StudyConfig, style: str, progress: bool) -> dict:
    from millipcd.workflows.dataset import build_dataset, room_name

    build = _build_config(cfg, style)
    if (out / "dataset.json").exists() and all((out / "patches" / room_name(i) / "done.json").exists()
                                               for i in range(build.rooms)):
        return {"skipped": True}
    m = build_dataset(out, build, workers=cfg.workers, progress=progress)
    if m["_errors"]:
        raise RuntimeError(f"{out}: {len(m['_errors'])} rooms failed, e.g. {m['_errors'][0]}")
    return {"skipped": False, "patches": m["counts"]}


def _train_step(run: Path, data: Path, cfg: StudyConfig, model: str, progress: bool, **options) -> dict:
    epochs = cfg.epochs if model == "millipcd" else cfg.epochs_deeppoint
    if model == "millipcd":
        from millipcd.model import read_checkpoint as read
        from millipcd.train import train as fit
        kwargs = {"preset": "small", "lr": cfg.lr, **options}
    else:
        from millipcd.baselines.deeppoint import read_deeppoint_checkpoint as read, train_deeppoint as fit
        kwargs = {}
    if (run / "last.pt").exists():
        if read(run / "last.pt")["epoch"] >= epochs:
            return {"skipped": True}
        return {"skipped": False, **fit(None, run, epochs=epochs, resume=True, progress=progress)}
    return {"skipped": False, **fit(data, run, epochs=epochs, batch_size=cfg.batch_size, seed=cfg.seed,
                                    device=cfg.device, val_every=cfg.val_every, progress=progress, **kwargs)}


def _eval_step(report: Path, data: Path, checkpoints: list[Path], cfg: StudyConfig, progress: bool) -> dict:
    from millipcd.evaluate import evaluate

    done = report / "results.json"
    if done.exists() and all(done.stat().st_mtime >= c.stat().st_mtime for c in checkpoints):
        return {"skipped": True}
    if any(not c.exists() for c in checkpoints):   # defensive: every training writes best.pt at its first validation
        raise FileNotFoundError(f"{[str(c) for c in checkpoints if not c.exists()][0]}: no such checkpoint")
    evaluate(data, report, checkpoints[0], checkpoints[1] if len(checkpoints) > 1 else None, split="test",
             gallery=cfg.gallery, seed=cfg.seed, device=cfg.device,
             workers=cfg.workers, progress=progress)
    return {"skipped": False}


def _identity(config: dict) -> dict:
    """The settings that fix the study's files; epochs may grow (training resumes), workers and device
    change nothing."""
    free = ("epochs", "epochs_deeppoint", "workers", "device", "ablations", "gallery")
    return {k: v for k, v in json.loads(json.dumps(config)).items() if k not in free}


def data_dirs(out, cfg: StudyConfig) -> tuple[Path, Path]:
    """The study's two patch datasets: the given ones, or ``out/data_A`` and ``out/data_B`` it builds."""
    out = Path(out)
    return (Path(cfg.data_a) if cfg.data_a else out / "data_A", Path(cfg.data_b) if cfg.data_b else out / "data_B")


def _describe(path: Path) -> str:
    """One line on how a given dataset was built (its manifest's ``build`` record)."""
    m = json.loads((path / "dataset.json").read_text())
    b = m.get("build", {})
    if "style" not in b:
        return f"`{path}` ({m['counts']})"
    p = b.get("patch", {})
    return (f"`{path}`: {b['rooms']} style-{b['style']} rooms (seed {b.get('seed')}), {p.get('poses')}-frame patches "
            f"every {p.get('stride') or p.get('poses')} frames, ground truth within {p.get('max_range')} m, "
            f"sim {json.dumps(b.get('sim', {}))}; patches {m['counts']}")


def run_study(out, cfg: StudyConfig = StudyConfig(), command: str = "", progress: bool = True) -> dict:
    """Run (or resume) the study in ``out``; returns the contents of ``steps.json`` (per-step wall time
    [s] of the invocation that did the work, and whether this invocation skipped it)."""
    _check(cfg)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    steps_path = out / "steps.json"
    steps = json.loads(steps_path.read_text()) if steps_path.exists() else {}
    old = steps.get("_config")
    if old is not None and _identity(old) != _identity(asdict(cfg)):
        raise ValueError(f"{steps_path}: the study in {out} was run with other settings ({json.dumps(old)}); "
                         "use another output folder")
    steps["_config"] = json.loads(json.dumps(asdict(cfg)))
    steps["_command"] = command = command or steps.get("_command", "")   # a resumed run keeps the first command
    data_a, data_b = data_dirs(out, cfg)
    ck = [out / "run_millipcd" / "best.pt", out / "run_deeppoint" / "best.pt"]
    given = {"skipped": True}
    plan = [("dataset_A", lambda: given if cfg.data_a else _dataset_step(data_a, cfg, "A", progress)),
            ("dataset_B", lambda: given if cfg.data_b else _dataset_step(data_b, cfg, "B", progress)),
            ("train_millipcd", lambda: _train_step(out / "run_millipcd", data_a, cfg, "millipcd", progress)),
            ("train_deeppoint", lambda: _train_step(out / "run_deeppoint", data_a, cfg, "deeppoint", progress)),
            ("evaluate_A", lambda: _eval_step(out / "eval_A", data_a, ck, cfg, progress)),
            ("evaluate_B", lambda: _eval_step(out / "eval_B", data_b, ck, cfg, progress))]
    for a in cfg.ablations:
        run, opts = out / f"run_millipcd_{a}", ABLATIONS[a]
        plan += [(f"train_millipcd_{a}", lambda run=run, opts=opts: _train_step(run, data_a, cfg, "millipcd",
                                                                                progress, **opts)),
                 (f"evaluate_A_{a}", lambda run=run, a=a: _eval_step(out / f"eval_A_{a}", data_a,
                                                                      [run / "best.pt"], cfg, progress))]
    for name, fn in plan:
        t0 = time.perf_counter()
        info = fn()
        rec = steps.get(name, {})
        if not info.get("skipped"):
            rec = {**info, "wall_s": time.perf_counter() - t0}
        rec["skipped"] = bool(info.get("skipped"))
        steps[name] = rec
        steps_path.write_text(json.dumps(steps, indent=1))
    (out / "summary.md").write_text(summary_markdown(out, cfg, steps, command))
    return steps


def summary_markdown(out: Path, cfg: StudyConfig, steps: dict, command: str = "") -> str:
    from millipcd.evaluate import LABELS, table6

    res = {k: json.loads((out / f"eval_{k}" / "results.json").read_text()) for k in ("A", "B")}
    dirs = dict(zip("AB", data_dirs(out, cfg)))
    counts = {k: json.loads((dirs[k] / "dataset.json").read_text())["counts"] for k in ("A", "B")}
    lines = ["# MilliPCD study: simulated buildings A (seen) and B (unseen)", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    if cfg.data_a or cfg.data_b:
        lines += [f"Dataset A: {_describe(dirs['A'])}.", f"Dataset B: {_describe(dirs['B'])}.", ""]
    else:
        lines += [f"Datasets: A {cfg.rooms_a} rooms, patches {counts['A']}; B {cfg.rooms_b} rooms, patches "
                  f"{counts['B']}. {cfg.poses} poses per patch, {cfg.input_points} input -> {cfg.output_points} "
                  f"ground-truth points, {cfg.loops} chirp loops, {cfg.rays} rays per pose."]
    lines += [f"Training on A's train rooms: MilliPCD small preset {cfg.epochs} epochs (Adam lr {cfg.lr:g}), "
              f"DeepPoint {cfg.epochs_deeppoint} epochs, batch {cfg.batch_size}; evaluated with each run's best.pt.",
              ""]
    for key, title in (("A", "A-test (building seen in training), Table 6 layout"),
                       ("B", "B (unseen building, models trained on A), Section 6.2.3")):
        r = res[key]
        lines += [f"## {title}", "", f"{r['patches']} patches; metres, lower is better.", "", table6(r["methods"]), ""]
        for name, bar in (("traditional", 0.56), ("deeppoint", 0.78)):
            v = r["ratios"].get(f"millipcd_over_{name}_median_l1_chamfer")
            if v is not None:
                lines.append(f"- MilliPCD / {LABELS[name]} median L1-ChD: {v:.2f} (paper: {bar})")
        lines.append("")
    med_a, med_b = (res[k]["methods"]["millipcd"]["l1_chamfer"]["median"] for k in ("A", "B"))
    lines += [f"Unseen building: MilliPCD median L1-ChD on B / on A = {med_b / med_a:.2f} (paper: at most ~1.10).", ""]
    if cfg.ablations:
        lines += ["## Ablations on A-test (MilliPCD variants; paper Fig. 12, Table 9)", "",
                  "| variant | median L1-ChD | 90th pct L1-ChD | median EMD | 90th pct EMD |", "|---|---:|---:|---:|---:|"]
        variants = [("MilliPCD (exp score)", out / "eval_A")] + [(v, out / f"eval_A_{v}") for v in cfg.ablations]
        for name, path in variants:
            st = json.loads((path / "results.json").read_text())["methods"]["millipcd"]
            lines.append(f"| {name} | " + " | ".join(f"{st[k][q]:.3f}" for k in ("l1_chamfer", "emd")
                                                     for q in ("median", "p90")) + " |")
        lines.append("")
    lines += ["## Time per step (wall clock of the run that did it)", "", "| step | wall [s] |", "|---|---:|"]
    given = {"dataset_A": cfg.data_a, "dataset_B": cfg.data_b}
    lines += [f"| {k} | " + ("given" if given.get(k) else f"{v['wall_s']:.0f}" if "wall_s" in v else "—") + " |"
              for k, v in steps.items() if not k.startswith("_")]
    lines += ["", "Reports: `eval_A/report.md`, `eval_B/report.md` (CDFs, galleries, per-patch CSVs beside them).", ""]
    return "\n".join(lines)
