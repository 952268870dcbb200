"""``millipcd demo [-o DIR]``: the whole pipeline on a built-in default room."""

from __future__ import annotations

from millipcd.cli.types import nonneg_int, positive_float


def register(sub):
    p = sub.add_parser("demo", help="the main job: built-in room -> simulated scan -> imaging -> network -> pictures")
    p.add_argument("-o", "--output", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--room", default="small_office", help="built-in room (see `millipcd room list`)")
    p.add_argument("--seconds", type=positive_float, default=8.0, help="length of the simulated scan [s]")
    p.add_argument("--seed", type=nonneg_int, default=0, help="(default 0)")
    p.add_argument("--checkpoint", default=None, help="network checkpoint (default: the shipped weights)")
    p.set_defaults(func=run)


def run(args):
    from millipcd.workflows.demo import run_demo

    m = run_demo(args.output, room=args.room, seconds=args.seconds, seed=args.seed, checkpoint=args.checkpoint)
    c, d = m["coarse"], m["dense"]
    print(f"\n{args.output}: {m['frames']} frames of {args.room}")
    print(f"  against the ground truth the scan saw within {m['ground_truth_max_range_m']:g} m "
          f"(traditional gated to the same {m['coarse_gate_m']:g} m of the radar's path):")
    for label, v in (("traditional (backprojection)", c), ("MilliPCD (network)", d)):
        print(f"  {label:29s} {v['points']:6d} points  F@0.2 m {v['f_0.2']:.2f} (precision {v['precision_0.2']:.2f}, "
              f"recall {v['recall_0.2']:.2f})  L1-ChD {v['l1_chamfer']:.3f} m  EMD {v['emd']:.3f} m")
    print(f"  time per stage [s]: {m['timings_s']}")
    print(f"  look at: {args.output}/demo.png, {args.output}/viewer.html; clouds: coarse.ply dense.ply ground_truth.ply")
