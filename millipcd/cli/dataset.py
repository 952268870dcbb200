"""``millipcd dataset build|derive|from-captures ...``: patch datasets."""

from __future__ import annotations


def _patch_args(p, poses_default=750):
    p.add_argument("--poses", type=int, default=poses_default, help="frames per patch (paper: 250/500/750)")
    p.add_argument("--stride", type=int, default=None, help="frames between patch starts (default: --poses, no overlap)")
    p.add_argument("--input-points", type=int, default=1024)
    p.add_argument("--output-points", type=int, default=2048)
    p.add_argument("--min-input-points", type=int, default=64)
    p.add_argument("--gt-max-range", type=float, default=5.0,
                   help="ground truth only within this distance of a patch pose [m] (default 5)")
    p.add_argument("--input-max-range", type=float, default=None,
                   help="coarse points only within this distance of a patch pose [m] (default: all)")
    p.add_argument("--seed", type=int, default=0)


def register(sub):
    p = sub.add_parser("dataset", help="build patch datasets from simulated rooms or real captures")
    dsub = p.add_subparsers(dest="dataset_command", metavar="SUBCOMMAND", required=True)

    b = dsub.add_parser("build", help="rooms (scenes/) -> simulated scans (sim/) -> patches; resumable")
    b.add_argument("-o", "--output", required=True, help="dataset folder")
    b.add_argument("--style", choices=["A", "B"], default="A")
    b.add_argument("--rooms", type=int, default=10)
    b.add_argument("--patches-per-room", type=int, default=2)
    b.add_argument("--workers", type=int, default=1, help="local processes (one room per task)")
    b.add_argument("--ray", default=None, metavar="ADDRESS", help="run the room tasks on a Ray cluster ('local' starts one)")
    b.add_argument("--split", default="8:1:1", help="train:val:test pattern cycled over room index (0:0:1 = all test)")
    b.add_argument("--fps", type=float, default=50.0)
    b.add_argument("--loops", type=int, default=None, help="chirp loops per simulated frame (sim default 4)")
    b.add_argument("--rays", type=int, default=None, help="rays per traced pose (sim default)")
    _patch_args(b)
    b.set_defaults(func=run_build)

    d = dsub.add_parser("derive", help="re-cut a built dataset's captures with other patch settings (no simulation)")
    d.add_argument("source", help="a folder made by 'dataset build'")
    d.add_argument("-o", "--output", required=True, help="new dataset folder (rooms/ and captures/ link to SOURCE)")
    d.add_argument("--poses", type=int, help="frames per patch (default: SOURCE's)")
    d.add_argument("--stride", type=int, help="frames between patch starts (default: SOURCE's)")
    d.add_argument("--input-points", type=int, help="(default: SOURCE's)")
    d.add_argument("--output-points", type=int, help="ground-truth points per patch (default: SOURCE's)")
    d.add_argument("--gt-max-range", type=float, dest="max_range", help="[m] (default: SOURCE's)")
    d.add_argument("--input-max-range", type=float, help="coarse points within this distance of a pose [m] "
                   "(default: SOURCE's)")
    d.add_argument("--workers", type=int, default=1, help="local processes (one room per task)")
    d.set_defaults(func=run_derive)

    m = dsub.add_parser("merge", help="one dataset of the patches of several (e.g. styles A and B), linked, not copied")
    m.add_argument("sources", nargs="+", help="dataset folders with the same point counts and patch settings")
    m.add_argument("-o", "--output", required=True, help="new dataset folder")
    m.set_defaults(func=run_merge)

    c = dsub.add_parser("from-captures", help="patches of captures that have ground truth (e.g. hw import --cloud)")
    c.add_argument("captures", nargs="+")
    c.add_argument("-o", "--output", required=True)
    c.add_argument("--split", choices=["train", "val", "test"], default="train")
    _patch_args(c)
    c.set_defaults(func=run_from_captures)


def _patch_config(args):
    from millipcd.patches import PatchConfig

    return PatchConfig(poses=args.poses, stride=args.stride, input_points=args.input_points,
                       output_points=args.output_points, min_input_points=args.min_input_points,
                       max_range=args.gt_max_range, input_max_range=args.input_max_range)


def run_build(args):
    from millipcd.workflows.dataset import BuildConfig, build_dataset

    split = tuple(int(x) for x in args.split.split(":"))
    if len(split) != 3 or sum(split) == 0 or min(split) < 0:
        raise ValueError(f"--split {args.split!r}: expected train:val:test counts such as 8:1:1")
    sim = {}
    if args.loops is not None:
        sim["num_loops"] = args.loops
    if args.rays is not None:
        sim["trace"] = {"rays": args.rays}
    cfg = BuildConfig(style=args.style, rooms=args.rooms, seed=args.seed, patch=_patch_config(args),
                      patches_per_room=args.patches_per_room, fps=args.fps, split=split, sim=sim)
    m = build_dataset(args.output, cfg, workers=args.workers, ray_address=args.ray)
    print(f"{args.output}/dataset.json: {len(m['rooms'])} rooms, {len(m['patches'])} patches "
          f"({m['counts']}), {len(m['skipped'])} skipped, {m['_wall_s']:.0f} s")
    for e in m["_errors"]:
        print(f"  failed: {e}")
    return 1 if m["_errors"] else 0


def run_derive(args):
    from millipcd.workflows.dataset import derive_dataset

    patch = {k: getattr(args, k) for k in ("poses", "stride", "input_points", "output_points", "max_range",
                                         "input_max_range")
             if getattr(args, k) is not None}
    m = derive_dataset(args.source, args.output, workers=args.workers, **patch)
    print(f"{args.output}/dataset.json: {len(m['rooms'])} rooms, {len(m['patches'])} patches "
          f"({m['counts']}), {len(m['skipped'])} skipped, {m['_wall_s']:.0f} s")
    for e in m["_errors"]:
        print(f"  failed: {e}")
    return 1 if m["_errors"] else 0


def run_merge(args):
    from millipcd.workflows.dataset import merge_datasets

    m = merge_datasets(args.sources, args.output)
    print(f"{args.output}/dataset.json: {len(m['rooms'])} rooms, {len(m['patches'])} patches ({m['counts']})")
    return 0


def run_from_captures(args):
    from millipcd.workflows.dataset import dataset_from_captures

    m = dataset_from_captures(args.captures, args.output, _patch_config(args), split=args.split, seed=args.seed)
    print(f"{args.output}/dataset.json: {len(m['patches'])} patches from {len(args.captures)} captures, "
          f"{len(m['skipped'])} skipped")
