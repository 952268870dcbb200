"""``millipcd train --model deeppoint``: the DeepPoint options and run function. Torch-free at import, so
``millipcd/cli/train.py`` can call :func:`register_deeppoint_args` while building its parser."""

from __future__ import annotations

import json


def register_deeppoint_args(parser) -> None:
    """Add the DeepPoint-only options to ``millipcd train``'s parser (the shared ones — --data, -o,
    --resume, --epochs, --batch-size, --device, --lr, --seed, --val-every, --no-augment, --quiet — are
    already there). Defaults: those of ``DeepPointTrainConfig``."""
    g = parser.add_argument_group("DeepPoint baseline (with --model deeppoint)")
    g.add_argument("--lr-d", type=float, help="discriminator learning rate (default 1e-4)")
    g.add_argument("--adv-weight", type=float, help="weight of the adversarial loss (default 0.01)")


def run_deeppoint(args) -> int:
    """``millipcd train --model deeppoint ...``: trains (or resumes) DeepPoint; prints the summary JSON."""
    from millipcd.baselines.deeppoint import DeepPointTrainConfig, train_deeppoint

    quiet = getattr(args, "quiet", False)
    if getattr(args, "resume", None):
        summary = train_deeppoint(args.data, args.resume, epochs=args.epochs, device=args.device, resume=True,
                                  progress=not quiet)
    else:
        if not args.data or not args.output:
            raise ValueError("--data DIR and -o RUN are required (or --resume RUN)")
        # Only the options given: --lr's default is None, so DeepPoint keeps its own (1e-3) unless --lr is
        # given, any value included (1e-4 too).
        options = {k: getattr(args, k) for k in ("lr", "lr_d", "adv_weight", "val_every")
                   if getattr(args, k, None) is not None}
        summary = train_deeppoint(args.data, args.output, epochs=args.epochs, batch_size=args.batch_size,
                                  seed=getattr(args, "seed", 0), device=getattr(args, "device", "cpu"),
                                  progress=not quiet, augment=not getattr(args, "no_augment", False), **options)
    print(json.dumps(summary))
    return 0
