"""Does fine-tuning help? Pretrain on style-A rooms, fine-tune on k style-B rooms, score on B test rooms.

For each k in ``--ks`` (default 0, 2, 5, 10) the network pretrained on style A (office plasterboard rooms) is
fine-tuned (``train --init``) on the train patches of the first k style-B rooms (concrete, taller, other
furniture: the paper's unseen building), and a network of the same preset is trained from scratch on the
same k rooms; both are scored on the patches of the B test rooms (``millipcd evaluate``: median F@0.2 m,
precision, recall and L1-Chamfer, the coarse cloud beside them). k = 0 is the pretrained network as it is.
Every step is skipped when its output exists, so an interrupted run resumes.

    .venv/bin/python benchmarks/finetune_curve.py --out runs/finetune           # the full curve (about an hour)
    .venv/bin/python benchmarks/finetune_curve.py --out /tmp/ft --quick         # tiny rooms, end to end
    # a study's A dataset and its A-trained shipped decoder as the pretrained network (nothing pretrained here;
    # B is built with A's patch settings, from-scratch runs take the checkpoint's preset and model options)
    .venv/bin/python benchmarks/finetune_curve.py --out runs/ft --data-a runs/study/data_A \
        --pretrained runs/study/run_millipcd_local/best.pt
    # the shipped recipe's 50 style-A rooms (scripts/train_shipped_weights.sh), pretrained here with the shipped
    # weights' preset and model options (the model card's table)
    .venv/bin/python benchmarks/finetune_curve.py --out runs/ft --data-a runs/nA \
        --architecture-of millipcd/weights/millipcd_surface_sim_AB.pt --b-rooms 30

``--freeze score --finetune-lr 3e-3 --tag _frozen`` runs a fine-tune variant beside the default one (the data,
the pretrained network and the from-scratch runs are shared); ``--train-seed 1`` another seed of the fine-tunes
and from-scratch runs beside the first. Prints a table (k | fine-tuned | from scratch |
the paired per-patch differences | coarse) and ends with one JSON line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402

# The shipped weights' patch settings (scripts/train_shipped_weights.sh) and a tiny set for --quick.
FULL = {"patch": {"poses": 250, "stride": 125, "input_points": 2048, "output_points": 4096, "max_range": 5.0,
                  "input_max_range": 5.0},
        "patches_per_room": 2, "sim": {"num_loops": 2}, "a_rooms": 30, "b_rooms": 30, "split_b": (5, 1, 4),
        "pretrain_epochs": 20, "finetune_epochs": 10, "batch_size": 8, "emd_points": 1024}
QUICK = {"patch": {"poses": 12, "input_points": 64, "output_points": 128, "min_input_points": 4},
         "patches_per_room": 2, "sim": {"num_loops": 1, "trace": {"rays": 2000}}, "a_rooms": 1, "b_rooms": 3,
         "split_b": (1, 1, 1), "pretrain_epochs": 2, "finetune_epochs": 2, "batch_size": 2, "emd_points": 64}


def build(out: Path, style: str, rooms: int, split, s: dict, seed: int, workers: int, progress: bool) -> Path:
    from millipcd.patches import PatchConfig
    from millipcd.workflows.dataset import BuildConfig, build_dataset

    patch = s["patch"] if isinstance(s["patch"], PatchConfig) else PatchConfig(**s["patch"])
    cfg = BuildConfig(style=style, rooms=rooms, seed=seed, patch=patch,
                      patches_per_room=s["patches_per_room"], split=tuple(split), sim=s["sim"])
    build_dataset(out, cfg, workers=workers, progress=progress)
    return out


def settings_of(data_a: Path, s: dict) -> dict:
    """``s`` with the patch, scan length and simulator settings of the dataset ``data_a`` (its build.json), so
    that B's patches are the size the network trained on A takes."""
    from millipcd.workflows.dataset import BuildConfig

    path = Path(data_a) / "build.json"
    if not path.is_file():
        raise SystemExit(f"{path}: no such file (--data-a takes a `millipcd dataset build` folder)")
    b = BuildConfig.from_dict(json.loads(path.read_text()))
    return {**s, "patch": b.patch, "patches_per_room": b.patches_per_room, "sim": b.sim}


def architecture_of(checkpoint: Path) -> dict:
    """The preset and model options a checkpoint was trained with (its train_config), for the from-scratch runs."""
    from millipcd.model import read_checkpoint

    tc = read_checkpoint(checkpoint)["train_config"]
    return {"preset": tc["preset"], "model_options": dict(tc.get("model_options") or {})}


def fit(data: Path, run: Path, epochs: int, s: dict, init=None, progress: bool = True) -> Path:
    """The run's last.pt, trained unless it is there (the shipped recipe's optimiser: Adam 1e-3; the preset and
    model options of ``s``, default the surface preset). A fine-tune (``init``) takes ``s``'s ``finetune_lr``
    and keeps its ``freeze`` blocks fixed."""
    from millipcd.train import train

    last = run / "last.pt"
    if not last.is_file():
        tune = {"lr": s.get("finetune_lr", 1e-3), "freeze": tuple(s.get("freeze", ()))} if init is not None else {}
        train(data, run, preset=s.get("preset", "surface"), epochs=epochs, batch_size=s["batch_size"],
              **({"lr": 1e-3} | tune), val_every=max(1, epochs // 3), init=init, progress=progress,
              seed=s.get("train_seed", 0),
              **({"model_options": s["model_options"]} if s.get("model_options") and init is None else {}))
    return last


def score(data: Path, ckpt: Path, out: Path, s: dict, workers: int) -> dict:
    """Medians over the test patches: ``f``, ``precision``, ``recall``, ``l1_chamfer`` of the network and
    ``coarse_f`` of the range-gated coarse cloud."""
    from millipcd.evaluate import evaluate

    path = out / "results.json"
    res = (json.loads(path.read_text()) if path.is_file() else
           evaluate(data, out, checkpoint=ckpt, split="test", gallery=0, emd_points=s["emd_points"],
                    workers=workers, progress=False))
    m, t = res["methods"]["millipcd"], res["methods"]["traditional"]
    return {"f": m["f_0.2"]["median"], "precision": m["precision_0.2"]["median"],
            "recall": m["recall_0.2"]["median"], "l1_chamfer": m["l1_chamfer"]["median"],
            "coarse_f": t["f_0.2"]["median"], "patches": res["patches"],
            "per_patch_f": {p["file"]: p["millipcd_f_0.2"] for p in res["per_patch"]}}


def paired(a: dict, b: dict) -> dict:
    """``a`` against ``b`` on the test patches both scored: the mean of the per-patch F@0.2 differences a - b
    and on how many patches a is higher (a median of a few dozen patches can move while most patches do not)."""
    from millipcd.evaluate import paired_difference

    d = paired_difference(a["per_patch_f"], b["per_patch_f"])
    return {"mean_df": round(d["mean"], 4), "higher": d["higher_on"], "patches": d["patches"]}


def run(out: Path, ks, quick: bool, workers: int, seed: int = 0, progress: bool = True, data_a=None,
        pretrained=None, b_rooms: int | None = None, architecture_of_ckpt=None, freeze=(),
        finetune_lr: float = 1e-3, tag: str = "", train_seed: int = 0) -> dict:
    """The curve in ``out``. ``data_a``: a style-A dataset to use (B is then built with its patch settings);
    ``pretrained``: a checkpoint trained on style A to fine-tune (no pretraining here; from scratch takes its
    preset and model options). ``b_rooms``: style-B rooms (split by ``split_b``; default the settings').
    ``architecture_of_ckpt``: pretrain and train from scratch with this checkpoint's preset and model options
    (e.g. the shipped weights') without using its weights. ``freeze``, ``finetune_lr``: the fine-tunes' frozen
    blocks and learning rate; ``tag`` names their run folders (``finetune<tag>_k<k>``) so variants share the
    data, the pretrained network and the from-scratch runs. ``train_seed``: the seed of the fine-tunes and
    from-scratch runs (not of the pretraining); another seed runs in folders of its own (``..._seed<N>``)."""
    from millipcd.workflows.dataset import subset_dataset

    s = dict(QUICK if quick else FULL)
    if data_a is not None:
        s = settings_of(data_a, s)
    if pretrained is not None:
        s |= architecture_of(pretrained)
    elif architecture_of_ckpt is not None:
        s |= architecture_of(architecture_of_ckpt)
    if b_rooms is not None:
        s["b_rooms"] = b_rooms
    s |= {"freeze": list(freeze), "finetune_lr": float(finetune_lr), "train_seed": int(train_seed)}
    again = f"_seed{train_seed}" if train_seed else ""
    t0 = time.time()
    b = build(out / "data_B", "B", s["b_rooms"], s["split_b"], s, seed + 1, workers, progress)
    if pretrained is not None:
        pre = Path(pretrained)
    else:
        a = (Path(data_a) if data_a is not None else build(out / "data_A", "A", s["a_rooms"],
                                                           (8, 1, 1) if not quick else (1, 0, 0), s, seed, workers,
                                                           progress))
        pre = fit(a, out / "pretrain_A", s["pretrain_epochs"], s, progress=progress)
    rows = []
    for k in ks:
        sub = out / f"data_B_k{k}"
        subset_dataset(b, sub, k)
        tuned = pre if k == 0 else fit(sub, out / f"finetune{tag}{again}_k{k}", s["finetune_epochs"], s, init=pre,
                                       progress=progress)
        row = {"k": k, "finetuned": score(sub, tuned, out / f"eval_finetune{'' if k == 0 else tag + again}_k{k}", s,
                                          workers)}
        if k > 0:
            scratch = fit(sub, out / f"scratch{again}_k{k}", s["pretrain_epochs"], s, progress=progress)
            row["scratch"] = score(sub, scratch, out / f"eval_scratch{again}_k{k}", s, workers)
            row["vs_scratch"] = paired(row["finetuned"], row["scratch"])
        row["vs_pretrained"] = paired(row["finetuned"], rows[0]["finetuned"]) if rows and rows[0]["k"] == 0 else None
        rows.append(row)
    for r in rows:
        for d in ("finetuned", "scratch"):
            if d in r:
                r[d].pop("per_patch_f")
    settings = {k: (json.loads(json.dumps(dataclasses.asdict(v))) if dataclasses.is_dataclass(v) else v)
                for k, v in s.items()}
    return {"rows": rows, "settings": settings, "data_a": None if data_a is None else str(data_a),
            "pretrained": None if pretrained is None else str(pretrained), "wall_s": round(time.time() - t0, 1)}


def table(result: dict) -> str:
    def cell(d):
        return "-" if d is None else f"{d['f']:.3f} (P {d['precision']:.2f} R {d['recall']:.2f})"

    def vs(d):
        return "-" if not d else f"{d['mean_df']:+.3f} ({d['higher']}/{d['patches']})"

    lines = ["| B rooms k | fine-tuned from A: F@0.2 | from scratch on k: F@0.2 | fine-tuned - scratch, per patch "
             "(higher on) | fine-tuned - k=0, per patch | coarse F@0.2 | test patches |",
             "|---:|---|---|---|---|---:|---:|"]
    for r in result["rows"]:
        lines.append(f"| {r['k']} | {cell(r['finetuned'])} | {cell(r.get('scratch'))} | {vs(r.get('vs_scratch'))} "
                     f"| {vs(r.get('vs_pretrained'))} | {r['finetuned']['coarse_f']:.3f} | "
                     f"{r['finetuned']['patches']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="work folder (resumable)")
    ap.add_argument("--ks", help="numbers of style-B train rooms, comma-separated (default 0,2,5,10; --quick 0,1)")
    ap.add_argument("--quick", action="store_true", help="tiny rooms and two epochs: the pipeline end to end")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--b-rooms", type=int, metavar="N", help="style-B rooms, split 5:1:4 (default 30; --quick 3); "
                    "the largest k must not exceed the train rooms")
    ap.add_argument("--data-a", type=Path, metavar="DIR",
                    help="use this style-A dataset (e.g. a study's data_A) instead of building one; B takes its "
                         "patch settings")
    ap.add_argument("--pretrained", type=Path, metavar="CKPT",
                    help="fine-tune this A-trained checkpoint (e.g. a study's run_millipcd_local/best.pt) instead "
                         "of pretraining; from scratch takes its preset and model options")
    ap.add_argument("--architecture-of", type=Path, metavar="CKPT",
                    help="pretrain and train from scratch with this checkpoint's preset and model options (e.g. "
                         "the shipped weights'), not its weights")
    ap.add_argument("--freeze", default="", metavar="BLOCKS",
                    help="blocks the fine-tunes keep fixed, comma-separated (score, extractor, seed; default none)")
    ap.add_argument("--finetune-lr", type=float, default=1e-3, metavar="LR", help="the fine-tunes' learning rate")
    ap.add_argument("--tag", default="", help="suffix of the fine-tunes' run folders, for a variant beside "
                                              "another in the same --out")
    ap.add_argument("--train-seed", type=int, default=0, metavar="N",
                    help="seed of the fine-tunes and from-scratch runs (another seed beside the first, same data)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    if args.pretrained is not None and args.architecture_of is not None:
        ap.error("--architecture-of is for a network pretrained here; --pretrained brings its own")
    ks = [int(k) for k in (args.ks or ("0,1" if args.quick else "0,2,5,10")).split(",")]
    result = run(args.out, ks, args.quick, args.workers, progress=not args.quiet, data_a=args.data_a,
                 pretrained=args.pretrained, b_rooms=args.b_rooms, architecture_of_ckpt=args.architecture_of,
                 freeze=[b for b in args.freeze.split(",") if b], finetune_lr=args.finetune_lr, tag=args.tag,
                 train_seed=args.train_seed)
    print(table(result))
    print(json.dumps({"benchmark": "finetune_curve", "machine": machine(), **result}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
