"""``millipcd train``: train the MilliPCD network on a patch dataset (or resume / fine-tune a run)."""

from __future__ import annotations

import json

from millipcd.baselines.deeppoint_cli import register_deeppoint_args
from millipcd.cli.types import nonneg_float, nonneg_int, positive_float, positive_int


def register(sub) -> None:
    p = sub.add_parser("train", help="train the network on a patch dataset",
                       description="Train the MilliPCD network on a patch dataset (docs/CONTRACTS.md). "
                                   "Writes RUN/last.pt, best.pt, metrics.jsonl, loss_curve.png. "
                                   "Runs under torchrun for DistributedDataParallel.")
    p.add_argument("--model", choices=["millipcd", "deeppoint"], default="millipcd",
                   help="network: MilliPCD (default) or the DeepPoint baseline (millipcd.baselines.deeppoint)")
    p.add_argument("--data", help="patch dataset directory (optional with --resume)")
    p.add_argument("-o", "--output", metavar="RUN", help="run directory to create")
    p.add_argument("--resume", metavar="RUN", help="continue the run in RUN from its last.pt")
    p.add_argument("--preset", choices=["surface", "paper", "small"], default="surface",
                   help="network: surface (the local surface decoder of the shipped weights; default), paper "
                        "(the paper's network) or small (the paper's decoder at CPU size)")
    p.add_argument("--epochs", type=positive_int, help="total epochs (default: surface 30, paper 700, small 100)")
    p.add_argument("--batch-size", type=positive_int, help="samples per step and process (default 16)")
    p.add_argument("--device", default="cpu", help="torch device, e.g. cpu, cuda, cuda:1 (default cpu)")
    p.add_argument("--init", metavar="CKPT", help="start from this checkpoint's weights (fine-tuning)")
    p.add_argument("--freeze", nargs="+", choices=["score", "extractor", "seed"], default=[],
                   help="blocks of --init to keep fixed")
    p.add_argument("--lr", type=positive_float, default=None,
                   help="Adam learning rate (default: MilliPCD 1e-4, DeepPoint 1e-3)")
    p.add_argument("--alpha", type=nonneg_float, default=1.0, help="weight of the score loss (default 1)")
    p.add_argument("--beta", type=nonneg_float, default=0.5, help="weight of the seed Chamfer loss (default 0.5)")
    p.add_argument("--emd-points", type=positive_int, default=512, help="subsample size of the EMD matching (default 512)")
    p.add_argument("--score-target", choices=["exp", "fractional", "normalised"], default="exp",
                   help="score target of an input point at distance d from the ground truth (default exp: exp(-d))")
    p.add_argument("--no-score-predictor", action="store_true", help="ablation: drop the score predictor")
    p.add_argument("--model-option", action="append", default=[], metavar="FIELD=JSON",
                   help="override a model config field of the preset, e.g. input_seeds=16 or frame='\"centroid\"' "
                        "(repeatable; fields: millipcd.model.ModelConfig)")
    p.add_argument("--no-augment", action="store_true", help="no rotation/translation augmentation")
    p.add_argument("--val-every", type=positive_int, default=5, help="validate every N epochs (default 5)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="(default 0)")
    p.add_argument("--workers", type=nonneg_int, default=0, help="data loader processes (default 0)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    register_deeppoint_args(p)
    p.set_defaults(func=run)


def parse_model_options(items: list[str]) -> dict:
    """``["input_seeds=16", 'frame="centroid"']`` -> ``{"input_seeds": 16, "frame": "centroid"}``; a bare
    word that is not JSON is taken as a string. One-line ValueError for an item without ``=``."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--model-option {item!r}: expected FIELD=VALUE")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def _check_run_args(args) -> None:
    """Errors that name the option: an unknown --model-option field, a RUN that already holds a run."""
    import dataclasses
    from pathlib import Path

    from millipcd.errors import InputError

    if args.model_option:
        from millipcd.model.network import ModelConfig

        from millipcd.model.network import PRESETS

        names = [f.name for f in dataclasses.fields(ModelConfig)]
        base = PRESETS.get(args.preset)
        for key, value in parse_model_options(args.model_option).items():
            if key not in names:
                raise InputError(f"--model-option {key}=...: {key!r} is not a field of the model config "
                                 f"(fields: {', '.join(names)})")
            want = type(getattr(base, key, None))
            ok = {bool: lambda v: isinstance(v, bool), int: lambda v: type(v) is int,
                  float: lambda v: type(v) in (int, float), str: lambda v: isinstance(v, str),
                  tuple: lambda v: isinstance(v, (list, tuple))}.get(want, lambda v: True)
            if not ok(value):
                raise InputError(f"--model-option {key}={json.dumps(value)}: expected "
                                 f"{'a list' if want is tuple else want.__name__} like the preset's "
                                 f"{json.dumps(getattr(base, key))}")
    if args.resume:
        if not (Path(args.resume) / "last.pt").is_file():
            raise InputError(f"--resume {args.resume}: no last.pt there (start a run with --data DIR -o RUN)")
    elif args.output and any((Path(args.output) / n).exists() for n in ("last.pt", "best.pt")):
        raise InputError(f"-o {args.output}: already holds a run (use --resume {args.output} to continue it, "
                         "or another -o)")


def run(args) -> int:
    given = [f"--{k.replace('_', '-')}" for k in ("lr_d", "adv_weight") if getattr(args, k, None) is not None]
    if given and getattr(args, "model", "millipcd") != "deeppoint":
        raise ValueError(f"{' and '.join(given)} {'applies' if len(given) == 1 else 'apply'} to --model deeppoint only")
    from millipcd.heap import retain_freed_memory

    # The command owns its process: keep freed memory in the heap for the next step (millipcd.heap).
    # Library callers of train() decide for their own process.
    retain_freed_memory()
    if getattr(args, "model", "millipcd") == "deeppoint":
        from millipcd.baselines.deeppoint_cli import run_deeppoint

        return run_deeppoint(args)
    from millipcd.errors import InputError
    from millipcd.train import train

    _check_run_args(args)
    if args.resume:
        summary = train(args.data, args.resume, epochs=args.epochs, device=args.device, resume=True,
                        progress=not args.quiet)
    else:
        if not args.data or not args.output:
            raise ValueError("--data DIR and -o RUN are required (or --resume RUN)")
        try:
            summary = _train_new(train, args)
        except ValueError as e:   # the model config the options make is invalid: name the options
            if args.model_option and ": model config: " in str(e):
                raise InputError(f"--model-option {' '.join(args.model_option)}: "
                                 f"{str(e).split(': model config: ', 1)[1]}") from None
            raise
    print(json.dumps(summary))
    return 0


def _train_new(train, args) -> dict:
    return train(args.data, args.output, preset=args.preset, epochs=args.epochs,
                 batch_size=args.batch_size, device=args.device, init=args.init, freeze=args.freeze,
                 progress=not args.quiet, lr=1e-4 if args.lr is None else args.lr, alpha=args.alpha, beta=args.beta,
                 emd_points=args.emd_points, score_target=args.score_target,
                 use_score=not args.no_score_predictor, augment=not args.no_augment,
                 val_every=args.val_every, seed=args.seed, num_workers=args.workers,
                 model_options=parse_model_options(args.model_option))
