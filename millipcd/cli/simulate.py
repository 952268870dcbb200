"""``millipcd simulate ROOM_DIR -o SCAN.capture.h5``: ray-traced handheld scan of a room (sim/)."""

from __future__ import annotations

import json

from millipcd.cli.types import float_in, int_in, nonneg_int, positive_int

# Bounds where memory or disk would run out first: an hour at 50 frames/s is 180,000 frames (~18 GB of ADC at
# 4 loops); the IWR6843's chirp loops per frame are at most 255; Sionna RT holds every ray of a pose in memory.
MAX_SECONDS, MAX_FPS, MAX_FRAMES = 3600.0, 1000.0, 180_000
MAX_LOOPS, MAX_RAYS, MAX_DEPTH = 255, 10_000_000, 10
SUFFIXES = (".capture.h5", ".h5")


def register(sub):
    p = sub.add_parser("simulate", help="simulate a handheld radar scan of a room folder (Sionna RT)",
                       description="Ray-trace a synthetic free-hand scan of ROOM_DIR with a 60 GHz IWR6843ISK and "
                                   "write it as a capture. An existing output is resumed from its last frame.")
    p.add_argument("room", metavar="ROOM_DIR", help="scene folder (room.json + meshes/), e.g. from `millipcd room builtin`")
    p.add_argument("-o", "--output", required=True, help="output *.capture.h5")
    p.add_argument("--seconds", type=float_in(0, MAX_SECONDS, lo_open=True), default=15.0,
                   help=f"scan duration [s] (default 15, at most {MAX_SECONDS:g})")
    p.add_argument("--fps", type=float_in(0, MAX_FPS, lo_open=True), default=50.0,
                   help=f"frames per second (default 50, at most {MAX_FPS:g})")
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed of trajectory, tracing and noise (default 0)")
    p.add_argument("--loops", type=int_in(1, MAX_LOOPS), default=4,
                   help=f"chirp loops per frame (default 4; the board's profile has 16; at most {MAX_LOOPS})")
    p.add_argument("--rays", type=int_in(1, MAX_RAYS), default=20_000,
                   help=f"rays per traced pose (default 20000, at most {MAX_RAYS:,})")
    p.add_argument("--max-depth", type=int_in(1, MAX_DEPTH), default=2,
                   help=f"interactions per path (default 2, at most {MAX_DEPTH})")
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


def check_args(args) -> None:
    """One-line errors for an output that is not a capture name and for a scan of too many frames."""
    from millipcd.errors import InputError

    if not args.output.endswith(SUFFIXES):
        raise InputError(f"{args.output}: -o must name a .capture.h5 file (simulate writes an HDF5 capture)")
    frames = args.seconds * args.fps
    if frames > MAX_FRAMES:
        raise InputError(f"--seconds {args.seconds:g} at --fps {args.fps:g} is {frames:,.0f} frames, more than the "
                         f"{MAX_FRAMES:,} (an hour at 50 frames/s) a scan may have")


def run(args):
    from sim.simulate import simulate

    check_args(args)

    figures = simulate(args.room, args.output, config_from_args(args), resume=not args.overwrite,
                       overwrite=args.overwrite, progress=not args.quiet)
    if args.json:
        print(json.dumps(figures))
    else:
        from millipcd.errors import plural

        print(f"{figures['path']}: {plural(figures['frames'], 'frame')} ({figures['frames_written']} simulated in "
              f"{figures['wall_s']:.1f} s, {figures['frames_per_s'] or 0:.1f} frames/s)")
    return 0
