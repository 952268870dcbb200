"""``millipcd simulate ROOM_DIR -o SCAN.capture.h5``: ray-traced handheld scan of a room (sim/)."""

from __future__ import annotations

import json

from millipcd.cli.types import nonneg_int, positive_float, positive_int


def register(sub):
    p = sub.add_parser("simulate", help="simulate a handheld radar scan of a room folder (Sionna RT)",
                       description="Ray-trace a synthetic free-hand scan of ROOM_DIR with a 60 GHz IWR6843ISK and "
                                   "write it as a capture. An existing output is resumed from its last frame.")
    p.add_argument("room", metavar="ROOM_DIR", help="scene folder (room.json + meshes/), e.g. from `millipcd room builtin`")
    p.add_argument("-o", "--output", required=True, help="output *.capture.h5")
    p.add_argument("--seconds", type=positive_float, default=15.0, help="scan duration [s] (default 15)")
    p.add_argument("--fps", type=positive_float, default=50.0, help="frames per second (default 50)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed of trajectory, tracing and noise (default 0)")
    p.add_argument("--loops", type=positive_int, default=4, help="chirp loops per frame (default 4; the board's profile has 16)")
    p.add_argument("--rays", type=positive_int, default=20_000, help="rays per traced pose (default 20000)")
    p.add_argument("--max-depth", type=positive_int, default=2, help="interactions per path (default 2)")
    p.add_argument("--keyframe-every", type=positive_int, default=10,
                   help="trace one pose per this many frames and carry paths to the others (default 10; 1 = every frame)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--specular-only", action="store_true", help="keep only paths without diffuse scattering")
    g.add_argument("--diffuse-only", action="store_true", help="keep only paths with diffuse scattering")
    p.add_argument("--no-hidden", action="store_true", help="no diffuse scatter from surfaces behind walls (sim.hidden)")
    p.add_argument("--no-through-wall", action="store_true",
                   help="no image returns of faces behind non-metal walls (sim.hidden; Sionna needs depth 5 for them)")
    p.add_argument("--sionna-diffuse", action="store_true",
                   help="single-bounce diffuse scatter from Sionna's solver (redrawn at every keyframe) instead of "
                        "world-fixed scatter points that stay coherent as the radar moves")
    p.add_argument("--no-noise", action="store_true", help="no thermal noise (quantisation stays)")
    p.add_argument("--pose-error", action="store_true",
                   help="record poses with phone-like drift and jitter (true poses still drive the tracer)")
    p.add_argument("--overwrite", action="store_true", help="start again instead of resuming an existing output")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the run's figures as JSON")
    p.set_defaults(func=run)


def config_from_args(args):
    from sim.raytrace import TraceOptions
    from sim.simulate import SimConfig
    from sim.trajectory import PoseErrorModel

    keep = "specular" if args.specular_only else "diffuse" if args.diffuse_only else "all"
    trace = TraceOptions(max_depth=args.max_depth, rays=args.rays, diffuse=not args.specular_only, keep=keep)
    return SimConfig(seconds=args.seconds, fps=args.fps, seed=args.seed, num_loops=args.loops,
                     keyframe_every=args.keyframe_every, trace=trace, noise=not args.no_noise,
                     hidden=not args.no_hidden, through_wall=not args.no_through_wall,
                     diffuse="sionna" if args.sionna_diffuse else "fixed", pose_error=PoseErrorModel() if args.pose_error else None)


def run(args):
    from sim.simulate import simulate

    figures = simulate(args.room, args.output, config_from_args(args), resume=not args.overwrite,
                       overwrite=args.overwrite, progress=not args.quiet)
    if args.json:
        print(json.dumps(figures))
    else:
        from millipcd.errors import plural

        print(f"{figures['path']}: {plural(figures['frames'], 'frame')} ({figures['frames_written']} simulated in "
              f"{figures['wall_s']:.1f} s, {figures['frames_per_s'] or 0:.1f} frames/s)")
    return 0
