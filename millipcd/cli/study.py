"""``millipcd study``: datasets A and B, MilliPCD and DeepPoint trained on A, Table 6 on A-test and on B."""

from __future__ import annotations

import sys

from millipcd.cli.types import nonneg_int, positive_float, positive_int, ratio, torch_device

from millipcd.workflows.study import ABLATIONS, StudyConfig

D = StudyConfig()


def register(sub) -> None:
    p = sub.add_parser("study", help="the paper's comparison on simulated buildings A and B (resumable)",
                       description="Build style-A and style-B datasets, train MilliPCD (small preset) and "
                                   "DeepPoint on A, evaluate Traditional / DeepPoint / MilliPCD on A-test and "
                                   "on B (unseen building); writes DIR/summary.md and the reports. Rerun the "
                                   "same command to resume; completed steps are skipped.")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="study folder")
    p.add_argument("--rooms-a", type=positive_int, default=D.rooms_a, help=f"style-A rooms (default {D.rooms_a})")
    p.add_argument("--rooms-b", type=positive_int, default=D.rooms_b, help=f"style-B rooms, all test (default {D.rooms_b})")
    p.add_argument("--split-a", type=ratio(3), default=tuple(D.split_a), metavar="TRAIN:VAL:TEST", help="A's train:val:test pattern (default 8:1:1)")
    p.add_argument("--poses", type=positive_int, default=D.poses, help=f"frames per patch (default {D.poses})")
    p.add_argument("--stride", type=positive_int, default=D.stride, help=f"frames between patch starts (default {D.stride})")
    p.add_argument("--patches-per-room", type=positive_int, default=D.patches_per_room,
                   help=f"scan length in patches of --poses frames (default {D.patches_per_room})")
    p.add_argument("--loops", type=positive_int, default=D.loops, help=f"chirp loops per frame (default {D.loops})")
    p.add_argument("--rays", type=positive_int, default=D.rays, help="rays per traced pose (default: the simulator's)")
    p.add_argument("--seed-b", type=nonneg_int, default=D.seed_b, help=f"seed of B's rooms (default {D.seed_b})")
    p.add_argument("--input-points", type=positive_int, default=D.input_points)
    p.add_argument("--output-points", type=positive_int, default=D.output_points)
    p.add_argument("--data-a", metavar="DIR", help="use this style-A patch dataset (millipcd dataset build) "
                                                   "instead of building DIR/data_A (--rooms-a etc. then unused)")
    p.add_argument("--data-b", metavar="DIR", help="use this unseen-building dataset instead of building DIR/data_B")
    p.add_argument("--lr", type=positive_float, default=D.lr, help=f"MilliPCD learning rate (default {D.lr:g})")
    p.add_argument("--epochs", type=positive_int, default=D.epochs, help=f"MilliPCD epochs (default {D.epochs})")
    p.add_argument("--epochs-deeppoint", type=positive_int, default=D.epochs_deeppoint)
    p.add_argument("--batch-size", type=positive_int, default=D.batch_size)
    p.add_argument("--workers", type=positive_int, default=D.workers, help="dataset-building processes")
    p.add_argument("--seed", type=nonneg_int, default=D.seed)
    p.add_argument("--device", type=torch_device, default=D.device)
    p.add_argument("--ablations", nargs="+", default=[], choices=list(ABLATIONS), metavar="VARIANT",
                   help=f"also train and evaluate these MilliPCD variants (Fig. 12, Tables 7-9): "
                        f"{', '.join(ABLATIONS)}; outputs_* and poses_* re-cut A's captures into "
                        f"DIR/data_A_<variant>")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args) -> int:
    from millipcd.workflows.study import run_study

    split = args.split_a
    cfg = StudyConfig(rooms_a=args.rooms_a, rooms_b=args.rooms_b, split_a=split, poses=args.poses,
                      stride=args.stride, patches_per_room=args.patches_per_room, loops=args.loops, rays=args.rays,
                      seed_b=args.seed_b,
                      input_points=args.input_points, output_points=args.output_points, epochs=args.epochs,
                      epochs_deeppoint=args.epochs_deeppoint, batch_size=args.batch_size, workers=args.workers,
                      seed=args.seed, device=args.device, ablations=tuple(args.ablations), lr=args.lr,
                      data_a=args.data_a, data_b=args.data_b)
    steps = run_study(args.output, cfg, command="millipcd " + " ".join(sys.argv[1:]), progress=not args.quiet)
    for name, rec in steps.items():
        if not name.startswith("_"):
            took = "skipped (complete)" if rec["skipped"] else f"{rec['wall_s']:.0f} s"
            print(f"{name}: {took}")
    print(f"{args.output}/summary.md")
    return 0
