"""``millipcd train``: train the MilliPCD network or the DeepPoint baseline on a patch dataset (or resume /
fine-tune a run). The options of the training settings are generated from the config dataclasses
(``millipcd.train_config.TrainConfig``, ``millipcd.baselines.deeppoint_config.DeepPointTrainConfig``):
their defaults, types and help live there only; an option of the other model is a one-line error."""

from __future__ import annotations

import json

from millipcd.baselines.deeppoint_config import DeepPointTrainConfig
from millipcd.cli.config_options import add_config_options, config_options, given_config_options
from millipcd.cli.types import torch_device
from millipcd.train_config import TrainConfig

# --model NAME -> its training config; the loop (millipcd.train.train_loop) is the same for every model
CONFIGS = {"millipcd": TrainConfig, "deeppoint": DeepPointTrainConfig}


def register(sub) -> None:
    p = sub.add_parser("train", help="train the network on a patch dataset",
                       description="Train the MilliPCD network (or the DeepPoint baseline) on a patch dataset "
                                   "(docs/CONTRACTS.md). Writes RUN/last.pt, best.pt, metrics.jsonl, "
                                   "loss_curve.png. Runs under torchrun for DistributedDataParallel.")
    p.add_argument("--model", choices=list(CONFIGS), default="millipcd",
                   help="network: MilliPCD (default) or the DeepPoint baseline (millipcd.baselines.deeppoint)")
    p.add_argument("--data", help="patch dataset directory (optional with --resume)")
    p.add_argument("-o", "--output", metavar="RUN", help="run directory to create")
    p.add_argument("--resume", metavar="RUN", help="continue the run in RUN from its last.pt (with --epochs: "
                                                   "a longer run; its other settings are kept)")
    p.add_argument("--device", type=torch_device, default="cpu",
                   help="torch device, e.g. cpu, cuda, cuda:1 (default cpu)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    actions = add_config_options(p, CONFIGS, "training settings (every model)")
    p.set_defaults(func=run, _config_actions=actions)   # {config field: its option}


def _check_model_options(model_options: dict, model: str, preset: str | None) -> None:
    """An unknown --model-option field, or a value of the wrong type: an error that names the option."""
    import dataclasses

    from millipcd.errors import InputError

    if model == "deeppoint":
        from millipcd.baselines.deeppoint import DeepPointConfig

        base, whose, which = DeepPointConfig(), "the model config", ""
    else:
        from millipcd.model_config import PRESETS

        base = PRESETS[preset or TrainConfig.preset]   # a config of its decoder, with its fields only
        whose, which = f"the {base.decoder} decoder's config", f"--preset {preset}; "
    names = [f.name for f in dataclasses.fields(base)]
    for key, value in model_options.items():
        if key not in names:
            raise InputError(f"--model-option {key}=...: {key!r} is not a field of {whose} "
                             f"({which}fields: {', '.join(names)})")
        want = type(getattr(base, key, None))
        ok = {bool: lambda v: isinstance(v, bool), int: lambda v: type(v) is int,
              float: lambda v: type(v) in (int, float), str: lambda v: isinstance(v, str),
              tuple: lambda v: isinstance(v, (list, tuple))}.get(want, lambda v: True)
        if not ok(value):
            raise InputError(f"--model-option {key}={json.dumps(value)}: expected "
                             f"{'a list' if want is tuple else want.__name__} like the preset's "
                             f"{json.dumps(getattr(base, key))}")


def _check_run_folder(args) -> None:
    from pathlib import Path

    from millipcd.errors import InputError

    if args.resume:
        if not (Path(args.resume) / "last.pt").is_file():
            raise InputError(f"--resume {args.resume}: no last.pt there (start a run with --data DIR -o RUN)")
    elif args.output and any((Path(args.output) / n).exists() for n in ("last.pt", "best.pt")):
        raise InputError(f"-o {args.output}: already holds a run (use --resume {args.output} to continue it, "
                         "or another -o)")


def run(args) -> int:
    from millipcd.errors import InputError

    model, actions = getattr(args, "model", "millipcd"), args._config_actions
    options = config_options(args, model, CONFIGS, actions)   # an option of the other model: one line
    if args.resume:
        kept = sorted(given_config_options(args) - {"epochs"})
        if kept:
            flags = " and ".join(actions[name].option_strings[-1] for name in kept)
            raise InputError(f"{flags}: a resumed run keeps the settings it was started with "
                             f"(--resume takes --epochs, --device, --data)")
    elif not args.data or not args.output:
        raise ValueError("--data DIR and -o RUN are required (or --resume RUN)")
    from millipcd.heap import retain_freed_memory

    # The command owns its process: keep freed memory in the heap for the next step (millipcd.heap).
    # Library callers of train() decide for their own process.
    retain_freed_memory()
    if options.get("model_options"):
        _check_model_options(options["model_options"], model, options.get("preset"))
    _check_run_folder(args)
    if model == "deeppoint":
        from millipcd.baselines.deeppoint import train_deeppoint as fit
    else:
        from millipcd.train import train as fit
    if args.resume:
        summary = fit(args.data, args.resume, epochs=args.epochs, device=args.device, resume=True,
                      progress=not args.quiet)
    else:
        try:
            summary = fit(args.data, args.output, device=args.device, progress=not args.quiet, **options)
        except ValueError as e:   # the model config the options make is invalid: name the options
            if options.get("model_options") and ": model config: " in str(e):
                given = " ".join(f"{k}={json.dumps(v)}" for k, v in options["model_options"].items())
                raise InputError(f"--model-option {given}: {str(e).split(': model config: ', 1)[1]}") from None
            raise
    print(json.dumps(summary))
    return 0
