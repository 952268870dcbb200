"""``millipcd study``: the paper's comparison (Table 6, Fig. 6) and its unseen-building experiment
(Section 6.2.3, Fig. 10) on simulated rooms, in one resumable command.

Steps, each skipped when its output is complete (so an interrupted study picks up where it stopped)::

    data_A/      style-A rooms, split train:val:test (default 8:1:1)     millipcd.workflows.dataset
    data_B/      style-B rooms, all test                                 (a room is done iff its done.json exists)
    run_millipcd/  MilliPCD, the paper's global decoder (small preset)  millipcd.train (resumed from last.pt)
    run_millipcd_local/  MilliPCD, the shipped local decoder (surface_far preset, lr 1e-3: the recipe of
                 scripts/train_shipped_weights.sh on the study's data)  millipcd.train
    run_deeppoint/ DeepPoint                                            millipcd.baselines.deeppoint
    eval_A/      all four methods on A's test rooms                      millipcd.evaluate (redone when a
    eval_B/      all four methods on every B room (unseen building)      checkpoint is newer than the report)
    run_millipcd_V/, eval_A_V/   optional ablations V of MilliPCD in ABLATIONS: no score predictor, other
                 score targets, other output sizes, other poses per patch (the last two on data_A_V/: A's
                 captures re-cut by millipcd.workflows.dataset.derive_dataset, nothing simulated again)
    run_millipcd_local_V/, eval_A_V/   optional ablations V of MilliPCD local: without its far children,
                 without the intensity feature, with the paper's dynamic graph
    summary.md   both Table 6 tables with P/R/F beside them, the paper's bars, time per step (the tables:
                 :func:`study_tables`); steps.json holds the timings

The four methods: Traditional (the coarse cloud, gated to the ground truth's range), DeepPoint, MilliPCD
(global decoder) and MilliPCD local (the shipped decoder); each learned one evaluated with its run's best.pt.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from millipcd.errors import RunFailed
from millipcd.options import option


@dataclass(frozen=True)
class Ablation:
    """A variant that changes one thing of a study model: of MilliPCD, the paper's ablations (Fig. 12, Tables
    7-9), or of MilliPCD local, what each of the shipped decoder's departures from the paper buys. ``model``:
    the method it varies ("millipcd" or "millipcd_local"), trained like it; ``train`` are millipcd.train options
    (``model_options``: fields of the model config over the method's preset); ``patch`` PatchConfig fields of a
    dataset re-cut from A's captures (``data_A_V/``, nothing simulated again). ``test_on``: "own" scores it on
    its own dataset's test patches (other poses per patch make other patches), "A" on A-test like the main
    model (another output size is resampled to A's ground-truth size, as the paper compares 1024/2048/4096
    outputs)."""
    train: dict = field(default_factory=dict)
    patch: dict = field(default_factory=dict)
    test_on: str = "A"
    model: str = "millipcd"


ABLATIONS = {"no_score": Ablation(train={"use_score": False}),
             "fractional": Ablation(train={"score_target": "fractional"}),
             "normalised": Ablation(train={"score_target": "normalised"}),
             "outputs_1024": Ablation(patch={"output_points": 1024}),
             "outputs_4096": Ablation(patch={"output_points": 4096}),
             "poses_500": Ablation(patch={"poses": 500}, test_on="own"),
             "poses_750": Ablation(patch={"poses": 750}, test_on="own"),
             # the shipped decoder without its far children (all 32 within 0.8 m x 1.5 m of their parent)
             "near_only": Ablation(model="millipcd_local", train={"model_options": {"far_children": 0}}),
             # ... without each point's relative log intensity among its features
             "no_intensity": Ablation(model="millipcd_local", train={"model_options": {"use_intensity": False}}),
             # ... with the paper's dynamic EdgeConv graph (neighbours in feature space) for the static xyz one
             "dynamic_graph": Ablation(model="millipcd_local", train={"model_options": {"dynamic_graph": True}})}


# Default sizes: the paper-sized study of weights 0.2.0 (40 A / 3 B rooms); docs/study.md's tables were run on
# the shipped recipe's datasets re-cut to these point counts (--data-a / --data-b; its scale and times are
# stated there). A field's metadata (millipcd.options) makes its option of millipcd study.
@dataclass(frozen=True)
class StudyConfig:
    rooms_a: int = field(default=40, metadata=option("style-A rooms", lo=1))
    rooms_b: int = field(default=3, metadata=option("style-B rooms, all test", lo=1))
    split_a: tuple = field(default=(8, 1, 1), metadata=option("A's train:val:test pattern", metavar="TRAIN:VAL:TEST"))
    poses: int = field(default=250, metadata=option("frames per patch", lo=1))
    # half-overlapping patches
    stride: int | None = field(default=125, metadata=option("frames between patch starts", lo=1))
    # 3 x 250 frames = 15 s at 50 fps (5 patches)
    patches_per_room: int = field(default=3, metadata=option("scan length in patches of --poses frames", lo=1))
    loops: int = field(default=2, metadata=option("chirp loops per simulated frame", lo=1))
    rays: int | None = field(default=None, metadata=option(
        "rays per traced pose", lo=1, default_help="the simulator's"))
    input_points: int = field(default=1024, metadata=option("coarse points per patch", lo=1))
    output_points: int = field(default=2048, metadata=option("ground-truth points per patch", lo=1))
    epochs: int = field(default=80, metadata=option("MilliPCD epochs (small preset)", lo=1))
    epochs_deeppoint: int = field(default=80, metadata=option("DeepPoint epochs", lo=1))
    # the shipped weights' recipe: 30 epochs at lr 1e-3 (scripts/train_shipped_weights.sh)
    epochs_local: int = field(default=30, metadata=option("MilliPCD local epochs (surface_far preset)", lo=1))
    lr_local: float = field(default=1e-3, metadata=option("MilliPCD local learning rate (Adam)", lo=0, lo_open=True))
    batch_size: int = field(default=8, metadata=option("samples per training step", lo=1))
    val_every: int = field(default=5, metadata=option("validate every N epochs", lo=1))
    workers: int = field(default=2, metadata=option("processes for dataset building and for the exact EMD", lo=1))
    seed: int = field(default=0, metadata=option("seed of A's rooms and of every training", lo=0))
    seed_b: int = field(default=100, metadata=option("seed of B's rooms", lo=0))
    device: str = field(default="cpu", metadata=option("torch device of the training and evaluation"))
    ablations: tuple = field(default=(), metadata=option(
        "also train and evaluate these variants of MilliPCD (Fig. 12, Tables 7-9): "
        f"{', '.join(k for k, v in ABLATIONS.items() if v.model == 'millipcd')}, and of MilliPCD local: "
        f"{', '.join(k for k, v in ABLATIONS.items() if v.model == 'millipcd_local')}; "
        "outputs_* and poses_* re-cut A's captures into DIR/data_A_<variant>", choices=tuple(ABLATIONS),
        metavar="VARIANT"))
    gallery: int = field(default=4, metadata=option("patches in each report's gallery.png", lo=0))
    # the paper's 1e-4 is for 700 epochs
    lr: float = field(default=3e-4, metadata=option("MilliPCD learning rate (Adam)", lo=0, lo_open=True))
    data_a: str | None = field(default=None, metadata=option(
        "use this style-A patch dataset (millipcd dataset build) instead of building DIR/data_A (--rooms-a etc. "
        "then unused)", metavar="DIR"))
    data_b: str | None = field(default=None, metadata=option(
        "use this unseen-building dataset instead of building DIR/data_B", metavar="DIR"))
    emd_points: int | None = field(default=None, metadata=option(
        "resample both clouds to this many points for the evaluation's exact EMD", lo=1,
        default_help="the ground truth's size, the paper's protocol"))


def _build_config(cfg: StudyConfig, style: str):
    from millipcd.patches import PatchConfig
    from millipcd.workflows.dataset import BuildConfig

    sim = {"num_loops": cfg.loops, **({"trace": {"rays": cfg.rays}} if cfg.rays else {})}
    return BuildConfig(style=style, rooms=cfg.rooms_a if style == "A" else cfg.rooms_b,
                       seed=cfg.seed if style == "A" else cfg.seed_b,
                       patch=PatchConfig(poses=cfg.poses, stride=cfg.stride, input_points=cfg.input_points,
                                         output_points=cfg.output_points),
                       patches_per_room=cfg.patches_per_room, split=cfg.split_a if style == "A" else (0, 0, 1),
                       sim=sim)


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
        raise RunFailed(f"{out}: {len(m['_errors'])} rooms failed, e.g. {m['_errors'][0]}")
    return {"skipped": False, "patches": m["counts"]}


def _train_step(run: Path, data: Path, cfg: StudyConfig, model: str, progress: bool, **options) -> dict:
    """Train (or resume, or skip when complete) ``model``: "millipcd" (small preset), "millipcd_local"
    (surface_far preset) or "deeppoint"."""
    epochs = {"millipcd": cfg.epochs, "millipcd_local": cfg.epochs_local}.get(model, cfg.epochs_deeppoint)
    if model.startswith("millipcd"):
        from millipcd.model import read_checkpoint as read
        from millipcd.train import train as fit
        kwargs = ({"preset": "small", "lr": cfg.lr} if model == "millipcd"
                  else {"preset": "surface_far", "lr": cfg.lr_local}) | options
    else:
        from millipcd.baselines.deeppoint import read_deeppoint_checkpoint as read, train_deeppoint as fit
        kwargs = {}
    if (run / "last.pt").exists():
        if read(run / "last.pt")["epoch"] >= epochs:
            return {"skipped": True}
        return {"skipped": False, **fit(None, run, epochs=epochs, resume=True, progress=progress)}
    return {"skipped": False, **fit(data, run, epochs=epochs, batch_size=cfg.batch_size, seed=cfg.seed,
                                    device=cfg.device, val_every=cfg.val_every, progress=progress, **kwargs)}


def _eval_step(report: Path, data: Path, checkpoints: dict[str, Path], cfg: StudyConfig, progress: bool) -> dict:
    """Evaluate ``checkpoints`` ({method of millipcd.evaluate's registry: checkpoint}) and Traditional on
    ``data``'s test split, unless ``report`` holds a complete evaluation newer than every checkpoint."""
    from millipcd.evaluate import evaluate

    done = report / "results.json"
    if (done.exists() and all(done.stat().st_mtime >= c.stat().st_mtime for c in checkpoints.values())
            and set(json.loads(done.read_text())["methods"]) >= set(checkpoints)):
        return {"skipped": True}
    missing = [str(c) for c in checkpoints.values() if not c.exists()]
    if missing:   # defensive: every training writes best.pt at its first validation
        raise FileNotFoundError(f"{missing[0]}: no such checkpoint")
    evaluate(data, report, split="test", checkpoints=checkpoints, gallery=cfg.gallery, seed=cfg.seed,
             device=cfg.device, workers=cfg.workers, progress=progress, emd_points=cfg.emd_points)
    return {"skipped": False}


_BUILD_FIELDS = {"A": ("rooms_a", "split_a", "seed"), "B": ("rooms_b", "seed_b"),
                 "both": ("poses", "stride", "patches_per_room", "loops", "rays", "input_points", "output_points")}


def _identity(config: dict) -> dict:
    """The settings that fix the study's files; epochs may grow (training resumes), workers and device
    change nothing, and the dataset settings of a given dataset (--data-a/--data-b) are unused."""
    free = {"epochs", "epochs_deeppoint", "epochs_local", "workers", "device", "ablations", "gallery"}
    if config.get("data_a"):
        free |= set(_BUILD_FIELDS["A"]) - {"seed"}      # the seed still seeds the training
    if config.get("data_b"):
        free |= set(_BUILD_FIELDS["B"])
    if config.get("data_a") and config.get("data_b"):
        free |= set(_BUILD_FIELDS["both"])
    return {k: v for k, v in json.loads(json.dumps(config)).items() if k not in free}


def data_dirs(out, cfg: StudyConfig) -> tuple[Path, Path]:
    """The study's two patch datasets: the given ones, or ``out/data_A`` and ``out/data_B`` it builds."""
    out = Path(out)
    return (Path(cfg.data_a) if cfg.data_a else out / "data_A", Path(cfg.data_b) if cfg.data_b else out / "data_B")


def ablation_data(out, cfg: StudyConfig, name: str) -> Path:
    """The training data of ablation ``name``: A's, or ``out/data_A_<name>`` re-cut from A's captures."""
    return Path(out) / f"data_A_{name}" if ABLATIONS[name].patch else data_dirs(out, cfg)[0]


def ablation_run(out, name: str) -> Path:
    """The run folder of ablation ``name``: ``out/run_<its method>_<name>``."""
    return Path(out) / f"run_{ABLATIONS[name].model}_{name}"


def _derive_step(data: Path, data_a: Path, cfg: StudyConfig, name: str, progress: bool) -> dict:
    from millipcd.workflows.dataset import derive_dataset

    rooms = json.loads((data_a / "dataset.json").read_text())["rooms"]
    if (data / "dataset.json").exists() and all((data / "patches" / r["room"] / "done.json").exists() for r in rooms):
        return {"skipped": True}
    m = derive_dataset(data_a, data, workers=cfg.workers, progress=progress, **ABLATIONS[name].patch)
    if m["_errors"]:
        raise RunFailed(f"{data}: {len(m['_errors'])} rooms failed, e.g. {m['_errors'][0]}")
    return {"skipped": False, "patches": m["counts"]}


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
    # a study begun before a setting existed ran with its default (lr_local, emd_points: the new step's and
    # the evaluation's defaults)
    if old is not None and _identity({**asdict(StudyConfig()), **old}) != _identity(asdict(cfg)):
        raise ValueError(f"{steps_path}: the study in {out} was run with other settings ({json.dumps(old)}); "
                         "use another output folder")
    steps["_config"] = json.loads(json.dumps(asdict(cfg)))
    steps["_command"] = command = command or steps.get("_command", "")   # a resumed run keeps the first command
    data_a, data_b = data_dirs(out, cfg)
    ck = {m: out / f"run_{m}" / "best.pt" for m in ("millipcd", "deeppoint", "millipcd_local")}
    given = {"skipped": True}
    plan = [("dataset_A", lambda: given if cfg.data_a else _dataset_step(data_a, cfg, "A", progress)),
            ("dataset_B", lambda: given if cfg.data_b else _dataset_step(data_b, cfg, "B", progress)),
            ("train_millipcd", lambda: _train_step(out / "run_millipcd", data_a, cfg, "millipcd", progress)),
            ("train_deeppoint", lambda: _train_step(out / "run_deeppoint", data_a, cfg, "deeppoint", progress)),
            ("train_millipcd_local", lambda: _train_step(out / "run_millipcd_local", data_a, cfg, "millipcd_local",
                                                         progress)),
            ("evaluate_A", lambda: _eval_step(out / "eval_A", data_a, ck, cfg, progress)),
            ("evaluate_B", lambda: _eval_step(out / "eval_B", data_b, ck, cfg, progress))]
    for a in cfg.ablations:
        ab, run, data = ABLATIONS[a], ablation_run(out, a), ablation_data(out, cfg, a)
        if ab.patch:
            plan.append((f"dataset_A_{a}", lambda a=a, data=data: _derive_step(data, data_a, cfg, a, progress)))
        test = data if ab.test_on == "own" else data_a
        plan += [(f"train_{ab.model}_{a}", lambda run=run, data=data, ab=ab: _train_step(run, data, cfg, ab.model,
                                                                                     progress, **ab.train)),
                 (f"evaluate_A_{a}", lambda run=run, a=a, ab=ab, test=test: _eval_step(
                     out / f"eval_A_{a}", test, {ab.model: run / "best.pt"}, cfg, progress))]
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


def study_record(out, cfg: StudyConfig, steps: dict, command: str = "") -> dict:
    """What the study's tables are made of (:func:`study_tables`), from its output files: the command, the
    settings, each dataset's one-line description and patch counts, each evaluation's ``results.json``
    without its per-patch rows, and the per-step wall times. ``scripts/study_tables.py`` stores it as
    docs/study_results.json."""
    out = Path(out)
    dirs = dict(zip("AB", data_dirs(out, cfg)))
    evals = {}
    for k in ("A", "B"):
        r = json.loads((out / f"eval_{k}" / "results.json").read_text())
        evals[k] = {key: v for key, v in r.items() if key != "per_patch"}
    record = {"command": command, "config": json.loads(json.dumps(asdict(cfg))),
              "datasets": {k: {"describe": _describe(dirs[k]),
                               "counts": json.loads((dirs[k] / "dataset.json").read_text())["counts"]} for k in "AB"},
              "eval": evals,
              "wall_s": {k: v.get("wall_s") for k, v in steps.items() if not k.startswith("_")}}
    from millipcd.evaluate import paired_difference

    ablations = {}
    main_rows = (json.loads((out / "eval_A" / "results.json").read_text())["per_patch"] if cfg.ablations else [])
    for name in cfg.ablations:
        path = out / f"eval_A_{name}" / "results.json"
        if not path.exists():
            continue
        r, ab = json.loads(path.read_text()), ABLATIONS[name]
        ablations[name] = {"model": ab.model, "patches": r["patches"],
                           "train_patches": json.loads((ablation_data(out, cfg, name) / "dataset.json").read_text())
                           ["counts"]["train"],
                           "methods": {m: r["methods"][m] for m in (ab.model, "traditional")}}
        if ab.test_on == "A":           # the main model's patches: F@0.2 compared patch by patch
            key = f"{ab.model}_f_0.2"
            ablations[name]["f_0.2_minus_main"] = paired_difference({row["file"]: row[key] for row in r["per_patch"]},
                                                                    {row["file"]: row[key] for row in main_rows})
    if ablations:
        record["ablations"] = ablations
    return record


_HEADLINE = (("l1_chamfer", "median L1-ChD [m]"), ("emd", "median EMD [m]"), ("precision_0.2", "median P@0.2"),
             ("recall_0.2", "median R@0.2"), ("f_0.2", "median F@0.2"))


def study_tables(record: dict) -> str:
    """The study's results in Markdown from a :func:`study_record`: a headline table (medians on A-test and
    on B of every method), then per dataset the Table 6 layout, the P/R/F table and the ratios to the
    paper's bars, and the unseen-building ratio of each MilliPCD."""
    from millipcd.evaluate import LABELS, METHODS, prf_table, table6
    from millipcd.evaluate.report import ratio_lines

    res = record["eval"]
    cfg = record["config"]
    methods = [m for m in METHODS if m in res["A"]["methods"]]
    gate = res["A"].get("traditional_gate_m")
    lines = [f"Medians over patches; A-test {res['A']['patches']} patches, B {res['B']['patches']} patches. "
             "L1-ChD of the clouds as they are, exact EMD of both resampled to "
             f"{res['A'].get('emd_points', res['A']['output_points'])} points (lower is better); precision / "
             "recall / F at 0.2 m (higher is better). Traditional: the coarse cloud, "
             + (f"gated to {gate:g} m of the patch's radar positions (the ground truth's range)." if gate
                else "not range-gated (the patches hold no radar positions).")
             + f" MilliPCD: the paper's global decoder (small preset, {cfg['epochs']} epochs, lr {cfg['lr']:g}); "
             f"MilliPCD local: the shipped local decoder (surface_far preset, {cfg.get('epochs_local')} epochs, "
             f"lr {cfg.get('lr_local', 1e-3):g}); DeepPoint {cfg['epochs_deeppoint']} epochs; all trained on A's "
             "train rooms, each evaluated with its run's best.pt (each trainer's default: MilliPCD's best "
             "validation F@0.2, DeepPoint's best validation L1-ChD).", "",
             "| method | " + " | ".join(f"A {label}" for _, label in _HEADLINE) + " | "
             + " | ".join(f"B {label}" for _, label in _HEADLINE) + " |",
             "|---|" + "---:|" * (2 * len(_HEADLINE))]
    for m in methods:
        lines.append(f"| {LABELS[m]} | " + " | ".join(
            f"{res[k]['methods'][m][key]['median']:.3f}" for k in "AB" for key, _ in _HEADLINE) + " |")
    lines.append("")
    for key, title in (("A", "A-test (building seen in training), Table 6 layout"),
                       ("B", "B (unseen building, models trained on A), Section 6.2.3")):
        r = res[key]
        lines += [f"### {title}", "", f"{r['patches']} patches; metres, lower is better.", "",
                  table6(r["methods"]), "",
                  "Precision / recall / F at 0.1, 0.2, 0.3 m (higher is better; Traditional "
                  + (f"gated to {r['traditional_gate_m']:g} m of the patch's radar positions" if r.get("traditional_gate_m")
                     else "not range-gated: the patches hold no radar positions") + "):", "",
                  prf_table(r["methods"]), ""] + ratio_lines(r["ratios"]) + [""]
    for m in ("millipcd", "millipcd_local"):
        if m in res["A"]["methods"] and m in res["B"]["methods"]:
            a, b = (res[k]["methods"][m] for k in "AB")
            lines.append(f"- Unseen building, {LABELS[m]}: median L1-ChD on B / on A = "
                         f"{b['l1_chamfer']['median'] / a['l1_chamfer']['median']:.2f} (paper: at most ~1.10); "
                         f"median F@0.2 on B / on A = {b['f_0.2']['median'] / max(a['f_0.2']['median'], 1e-12):.2f}")
    if record.get("ablations"):
        lines += ["", ablation_tables(record)]
    return "\n".join(lines + [""])


_MAIN_ROW = {"millipcd": "main (exp score)", "millipcd_local": "main (far children, intensity, static graph)"}


def ablation_tables(record: dict) -> str:
    """One table per varied method of a :func:`study_record`'s ablations: its main model's row (A-test of the
    main evaluation), then each variant's, on the patches the variant is scored on."""
    from millipcd.evaluate import LABELS

    a_train = record["datasets"]["A"]["counts"]["train"]
    main = record["eval"]["A"]
    lines = ["### Ablations: each variant changes one thing of its method and is trained the same way", "",
             "Other output sizes are scored on A-test, resampled to its ground-truth size; other poses per patch "
             "make other patches (re-cut from the same captures: fewer, longer ones), so those are scored on their "
             "own test patches, with the coarse cloud of the same patches beside them (and no per-patch comparison "
             "with the main model). Metres for L1-ChD and EMD.",
             ""]
    for model in ("millipcd", "millipcd_local"):
        names = [n for n, v in record["ablations"].items() if v["model"] == model]
        if not names or model not in main["methods"]:
            continue
        lines += [f"{LABELS[model]}:", "",
                  "| variant | train patches | test patches | Traditional median L1-ChD | median L1-ChD | "
                  "90th pct L1-ChD | median EMD | 90th pct EMD | Traditional median F@0.2 | median P@0.2 | "
                  "median R@0.2 | median F@0.2 | F@0.2 - main's, mean per patch (higher on) |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        rows = [(_MAIN_ROW[model], {"train_patches": a_train, "patches": main["patches"], "methods": main["methods"]})]
        rows += [(n, v) for n, v in record["ablations"].items() if n in names]
        for name, v in rows:
            st, trad = v["methods"][model], v["methods"]["traditional"]
            d = v.get("f_0.2_minus_main")
            paired = f"{d['mean']:+.3f} ({d['higher_on']}/{d['patches']})" if d else "—"
            lines.append(f"| {name} | {v['train_patches']} | {v['patches']} | {trad['l1_chamfer']['median']:.3f} | "
                         + " | ".join(f"{st[k][q]:.3f}" for k in ("l1_chamfer", "emd") for q in ("median", "p90"))
                         + f" | {trad['f_0.2']['median']:.3f} | "
                         + " | ".join(f"{st[k]['median']:.3f}" for k in ("precision_0.2", "recall_0.2", "f_0.2"))
                         + f" | {paired} |")
        lines.append("")
    return "\n".join(lines)


def summary_markdown(out: Path, cfg: StudyConfig, steps: dict, command: str = "") -> str:
    out = Path(out)
    record = study_record(out, cfg, steps, command)
    counts = {k: record["datasets"][k]["counts"] for k in "AB"}
    lines = ["# MilliPCD study: simulated buildings A (seen) and B (unseen)", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    if cfg.data_a or cfg.data_b:
        lines += [f"Dataset A: {record['datasets']['A']['describe']}.",
                  f"Dataset B: {record['datasets']['B']['describe']}.", ""]
    else:
        lines += [f"Datasets: A {cfg.rooms_a} rooms, patches {counts['A']}; B {cfg.rooms_b} rooms, patches "
                  f"{counts['B']}. {cfg.poses} poses per patch every {cfg.stride or cfg.poses} frames, "
                  f"{cfg.input_points} input -> {cfg.output_points} ground-truth points, {cfg.loops} chirp loops, "
                  f"{cfg.rays or 'default'} rays per pose."]
    lines += [f"Training on A's train rooms: MilliPCD small preset {cfg.epochs} epochs (Adam lr {cfg.lr:g}), "
              f"MilliPCD local surface_far preset {cfg.epochs_local} epochs (lr {cfg.lr_local:g}), "
              f"DeepPoint {cfg.epochs_deeppoint} epochs, batch {cfg.batch_size}; evaluated with each run's best.pt.",
              "", "## Results", "", study_tables(record)]
    lines += ["## Time per step (wall clock of the run that did it)", "", "| step | wall [s] |", "|---|---:|"]
    given = {"dataset_A": cfg.data_a, "dataset_B": cfg.data_b}
    lines += [f"| {k} | " + ("given" if given.get(k) else f"{v['wall_s']:.0f}" if "wall_s" in v else "—") + " |"
              for k, v in steps.items() if not k.startswith("_")]
    lines += ["", "Reports: `eval_A/report.md`, `eval_B/report.md` (CDFs, galleries, per-patch CSVs beside them).", ""]
    return "\n".join(lines)
