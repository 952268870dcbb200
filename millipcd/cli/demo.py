"""``millipcd demo [-o DIR]``: the whole pipeline on a built-in default room."""

from __future__ import annotations

from millipcd.cli.simulate import MAX_SECONDS
from millipcd.cli.types import float_in, nonneg_int


def register(sub):
    p = sub.add_parser("demo", help="the main job: built-in room -> simulated scan -> imaging -> network -> pictures")
    p.add_argument("-o", "--output", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--room", default="small_office", help="built-in room (see `millipcd room list`)")
    p.add_argument("--seconds", type=float_in(0, MAX_SECONDS, lo_open=True), default=8.0,
                   help=f"length of the simulated scan [s] (default 8, at most {MAX_SECONDS:g})")
    p.add_argument("--seed", type=nonneg_int, default=0, help="(default 0)")
    p.add_argument("--checkpoint", default=None, help="network checkpoint (default: the shipped weights)")
    p.set_defaults(func=run)


def run(args):
    from millipcd.workflows.demo import run_demo, summary_text

    m = run_demo(args.output, room=args.room, seconds=args.seconds, seed=args.seed, checkpoint=args.checkpoint)
    print(f"\n{args.output}: {m['frames']} frames of {args.room}")
    print(summary_text(m))
    print(f"  time per stage [s]: {m['timings_s']}")
    print(f"  look at: {args.output}/demo.png, {args.output}/viewer.html; clouds: coarse.ply dense.ply ground_truth.ply")
