"""``millipcd dataset build|derive|from-captures ...``: patch datasets."""

from __future__ import annotations

from millipcd.cli.config_options import add_config_options, config_from_args, config_options
from millipcd.cli.types import nonneg_int, positive_int, ratio


def register(sub):
    p = sub.add_parser("dataset", help="build patch datasets from simulated rooms or real captures")
    dsub = p.add_subparsers(dest="dataset_command", metavar="SUBCOMMAND", required=True)

    b = dsub.add_parser("build", help="rooms (scenes/) -> simulated scans (sim/) -> patches; resumable")
    b.add_argument("-o", "--output", required=True, help="dataset folder")
    b.add_argument("--workers", type=positive_int, default=1, help="local processes, one room per task (default 1)")
    b.add_argument("--ray", default=None, metavar="ADDRESS", help="run the room tasks on a Ray cluster ('local' starts one)")
    b.defer(_add_build_options)   # BuildConfig's and SimConfig's modules import torch: only for this command
    b.set_defaults(func=run_build)

    d = dsub.add_parser("derive", help="re-cut a built dataset's captures with other patch settings (no simulation)")
    d.add_argument("source", help="a folder made by 'dataset build'")
    d.add_argument("-o", "--output", required=True, help="new dataset folder (rooms/ and captures/ link to SOURCE)")
    d.add_argument("--workers", type=positive_int, default=1, help="local processes, one room per task (default 1)")
    d.defer(lambda d: d.set_defaults(_patch_actions=_add_patch_options(d, unset="SOURCE's")))
    d.set_defaults(func=run_derive)

    m = dsub.add_parser("merge", help="one dataset of the patches of several (e.g. styles A and B), linked, not copied")
    m.add_argument("sources", nargs="+", help="dataset folders with the same point counts and patch settings")
    m.add_argument("-o", "--output", required=True, help="new dataset folder")
    m.set_defaults(func=run_merge)

    c = dsub.add_parser("from-captures", help="patches of captures that have ground truth (e.g. hw import --cloud)")
    c.add_argument("captures", nargs="+")
    c.add_argument("-o", "--output", required=True)
    c.add_argument("--split", choices=["train", "val", "test"], default="train", help="(default train)")
    c.add_argument("--seed", type=nonneg_int, default=0, help="seed of the patch sampling (default 0)")
    c.defer(lambda c: c.set_defaults(_patch_actions=_add_patch_options(c)))
    c.set_defaults(func=run_from_captures)


def _add_patch_options(p, unset=None) -> dict:
    from millipcd.patches import PatchConfig

    return add_config_options(p, PatchConfig, "patch settings (millipcd.patches.PatchConfig)", unset=unset)


def _add_build_options(b) -> None:
    """BuildConfig's options (its PatchConfig's among them), and --loops, --rays, --height-range of the simulator's config."""
    from millipcd.workflows.dataset import BuildConfig
    from sim.simulate import SimConfig

    actions = add_config_options(b, BuildConfig, "dataset settings (millipcd.workflows.dataset.BuildConfig)",
                                 types={"split": ratio(3)})
    sim = add_config_options(b, SimConfig, "simulator settings (sim.simulate.SimConfig)",
                             only=("num_loops", "trace.rays", "style.height_range"), unset="the simulator's, {default}")
    b.set_defaults(_config_actions=actions, _sim_actions=sim)


def run_build(args):
    from millipcd.workflows.dataset import BuildConfig, build_dataset
    from sim.simulate import SimConfig

    sim = config_options(args, "SimConfig", {"SimConfig": SimConfig}, args._sim_actions)
    cfg = config_from_args(args, BuildConfig, args._config_actions, sim=_nested_dict(sim))
    _warn_empty_splits(cfg.rooms, cfg.split)
    m = build_dataset(args.output, cfg, workers=args.workers, ray_address=args.ray)
    _print_built(args.output, m)
    return 1 if m["_errors"] else 0


def _nested_dict(values: dict) -> dict:
    """{"trace.rays": 2000} -> {"trace": {"rays": 2000}}: BuildConfig.sim, the SimConfig fields given."""
    out: dict = {}
    for key, value in values.items():
        *heads, last = key.split(".")
        d = out
        for head in heads:
            d = d.setdefault(head, {})
        d[last] = value
    return out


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
    from millipcd.patches import PatchConfig
    from millipcd.workflows.dataset import derive_dataset

    patch = config_options(args, "PatchConfig", {"PatchConfig": PatchConfig}, args._patch_actions)   # given only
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

    from millipcd.patches import PatchConfig

    patch = config_from_args(args, PatchConfig, args._patch_actions)
    m = dataset_from_captures(args.captures, args.output, patch, split=args.split, seed=args.seed)
    from millipcd.errors import plural

    print(f"{args.output}/dataset.json: {plural(len(m['patches']), 'patch', 'patches')} from "
          f"{plural(len(args.captures), 'capture')}, "
          f"{len(m['skipped'])} skipped")
