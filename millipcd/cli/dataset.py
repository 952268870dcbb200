"""``millipcd dataset build|derive|from-captures ...``: patch datasets."""

from __future__ import annotations

from millipcd.cli.types import nonneg_int, positive_float, positive_int, ratio


def _patch_args(p, poses_default=750):
    p.add_argument("--poses", type=positive_int, default=poses_default,
                   help=f"frames per patch (paper: 250/500/750; default {poses_default})")
    p.add_argument("--stride", type=positive_int, default=None, help="frames between patch starts (default: --poses, no overlap)")
    p.add_argument("--input-points", type=positive_int, default=1024, help="coarse points per patch (default 1024)")
    p.add_argument("--output-points", type=positive_int, default=2048,
                   help="ground-truth points per patch (default 2048)")
    p.add_argument("--min-input-points", type=positive_int, default=64,
                   help="skip a patch with fewer coarse points (default 64)")
    p.add_argument("--gt-max-range", type=positive_float, default=5.0,
                   help="ground truth only within this distance of a patch pose [m] (default 5)")
    p.add_argument("--input-max-range", type=positive_float, default=None,
                   help="coarse points only within this distance of a patch pose [m] (default: all)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="(default 0)")


def register(sub):
    p = sub.add_parser("dataset", help="build patch datasets from simulated rooms or real captures")
    dsub = p.add_subparsers(dest="dataset_command", metavar="SUBCOMMAND", required=True)

    b = dsub.add_parser("build", help="rooms (scenes/) -> simulated scans (sim/) -> patches; resumable")
    b.add_argument("-o", "--output", required=True, help="dataset folder")
    b.add_argument("--style", choices=["A", "B"], default="A", help="A: modern office, B: older concrete building (default A)")
    b.add_argument("--rooms", type=positive_int, default=10, help="rooms to generate (default 10)")
    b.add_argument("--patches-per-room", type=positive_int, default=2,
                   help="scan length in patches of --poses frames (default 2)")
    b.add_argument("--workers", type=positive_int, default=1, help="local processes, one room per task (default 1)")
    b.add_argument("--ray", default=None, metavar="ADDRESS", help="run the room tasks on a Ray cluster ('local' starts one)")
    b.add_argument("--split", type=ratio(3), default=(8, 1, 1), metavar="TRAIN:VAL:TEST",
                   help="pattern cycled over room index (default 8:1:1; 0:0:1 = all test)")
    b.add_argument("--fps", type=positive_float, default=50.0, help="frames per second (default 50)")
    b.add_argument("--loops", type=positive_int, default=None, help="chirp loops per simulated frame (sim default 4)")
    b.add_argument("--rays", type=positive_int, default=None, help="rays per traced pose (sim default)")
    _patch_args(b)
    b.set_defaults(func=run_build)

    d = dsub.add_parser("derive", help="re-cut a built dataset's captures with other patch settings (no simulation)")
    d.add_argument("source", help="a folder made by 'dataset build'")
    d.add_argument("-o", "--output", required=True, help="new dataset folder (rooms/ and captures/ link to SOURCE)")
    d.add_argument("--poses", type=positive_int, help="frames per patch (default: SOURCE's)")
    d.add_argument("--stride", type=positive_int, help="frames between patch starts (default: SOURCE's)")
    d.add_argument("--input-points", type=positive_int, help="(default: SOURCE's)")
    d.add_argument("--output-points", type=positive_int, help="ground-truth points per patch (default: SOURCE's)")
    d.add_argument("--gt-max-range", type=positive_float, dest="max_range", help="[m] (default: SOURCE's)")
    d.add_argument("--input-max-range", type=positive_float, help="coarse points within this distance of a "
                   "pose [m] (default: SOURCE's)")
    d.add_argument("--workers", type=positive_int, default=1, help="local processes, one room per task (default 1)")
    d.set_defaults(func=run_derive)

    m = dsub.add_parser("merge", help="one dataset of the patches of several (e.g. styles A and B), linked, not copied")
    m.add_argument("sources", nargs="+", help="dataset folders with the same point counts and patch settings")
    m.add_argument("-o", "--output", required=True, help="new dataset folder")
    m.set_defaults(func=run_merge)

    c = dsub.add_parser("from-captures", help="patches of captures that have ground truth (e.g. hw import --cloud)")
    c.add_argument("captures", nargs="+")
    c.add_argument("-o", "--output", required=True)
    c.add_argument("--split", choices=["train", "val", "test"], default="train", help="(default train)")
    _patch_args(c)
    c.set_defaults(func=run_from_captures)


def _patch_config(args):
    from millipcd.patches import PatchConfig

    return PatchConfig(poses=args.poses, stride=args.stride, input_points=args.input_points,
                       output_points=args.output_points, min_input_points=args.min_input_points,
                       max_range=args.gt_max_range, input_max_range=args.input_max_range)


def run_build(args):
    from millipcd.workflows.dataset import BuildConfig, build_dataset

    split = args.split
    _warn_empty_splits(args.rooms, split)
    sim = {}
    if args.loops is not None:
        sim["num_loops"] = args.loops
    if args.rays is not None:
        sim["trace"] = {"rays": args.rays}
    cfg = BuildConfig(style=args.style, rooms=args.rooms, seed=args.seed, patch=_patch_config(args),
                      patches_per_room=args.patches_per_room, fps=args.fps, split=split, sim=sim)
    m = build_dataset(args.output, cfg, workers=args.workers, ray_address=args.ray)
    _print_built(args.output, m)
    return 1 if m["_errors"] else 0


def _print_built(output, m) -> None:
    from millipcd.errors import plural

    print(f"{output}/dataset.json: {plural(len(m['rooms']), 'room')}, {plural(len(m['patches']), 'patch', 'patches')} "
          f"({m['counts']}), {len(m['skipped'])} skipped, {m['_wall_s']:.0f} s")
    for e in m["_errors"]:
        print(f"  failed: {e}")


def _warn_empty_splits(rooms: int, split) -> None:
    """Say before simulating which splits will hold no room (``evaluate`` needs test, ``train`` train)."""
    import sys

    from millipcd.errors import plural
    from millipcd.workflows.dataset import split_of

    counts = {s: 0 for s in ("train", "val", "test")}
    for i in range(rooms):
        counts[split_of(i, split)] += 1
    empty = [s for k, (s, n) in enumerate(counts.items()) if n == 0 and split[k] > 0]  # 0 in the pattern: meant
    if empty:
        need = sum(split[:("train", "val", "test").index(empty[-1]) + 1])
        print(f"millipcd dataset build: warning: {plural(rooms, 'room')} with --split "
              f"{':'.join(map(str, split))} {'leaves' if rooms == 1 else 'leave'} the {' and '.join(empty)} split{'s' if len(empty) > 1 else ''} "
              f"empty ({', '.join(f'{s} {n}' for s, n in counts.items())}); use --rooms {need} or more, or "
              f"another --split", file=sys.stderr)


def run_derive(args):
    from millipcd.workflows.dataset import derive_dataset

    patch = {k: getattr(args, k) for k in ("poses", "stride", "input_points", "output_points", "max_range",
                                         "input_max_range")
             if getattr(args, k) is not None}
    m = derive_dataset(args.source, args.output, workers=args.workers, **patch)
    _print_built(args.output, m)
    return 1 if m["_errors"] else 0


def run_merge(args):
    from millipcd.workflows.dataset import merge_datasets

    m = merge_datasets(args.sources, args.output)
    print(f"{args.output}/dataset.json: {len(m['rooms'])} rooms, {len(m['patches'])} patches ({m['counts']})")
    return 0


def run_from_captures(args):
    from millipcd.workflows.dataset import dataset_from_captures

    m = dataset_from_captures(args.captures, args.output, _patch_config(args), split=args.split, seed=args.seed)
    from millipcd.errors import plural

    print(f"{args.output}/dataset.json: {plural(len(m['patches']), 'patch', 'patches')} from "
          f"{plural(len(args.captures), 'capture')}, "
          f"{len(m['skipped'])} skipped")
