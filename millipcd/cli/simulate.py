"""``millipcd simulate ROOM_DIR -o SCAN.capture.h5``: ray-traced handheld scan of a room (sim/)."""

from __future__ import annotations

import json

from millipcd.cli.config_options import add_config_options, config_from_args
from millipcd.cli.types import float_in, int_in

# Bounds where memory or disk would run out first: an hour at 50 frames/s is 180,000 frames (~18 GB of ADC at
# 4 loops); the IWR6843's chirp loops per frame are at most 255; Sionna RT holds every ray of a pose in memory.
MAX_SECONDS, MAX_FPS, MAX_FRAMES = 3600.0, 1000.0, 180_000
MAX_LOOPS, MAX_RAYS, MAX_DEPTH = 255, 10_000_000, 10
SUFFIXES = (".capture.h5", ".h5")
SIM_TYPES = {"seconds": float_in(0, MAX_SECONDS, lo_open=True), "fps": float_in(0, MAX_FPS, lo_open=True),
             "num_loops": int_in(1, MAX_LOOPS), "trace.rays": int_in(1, MAX_RAYS), "trace.max_depth": int_in(1, MAX_DEPTH)}


def register(sub):
    p = sub.add_parser("simulate", help="simulate a handheld radar scan of a room folder (Sionna RT)",
                       description="Ray-trace a synthetic free-hand scan of ROOM_DIR with a 60 GHz IWR6843ISK and "
                                   "write it as a capture. An existing output is resumed from its last frame.")
    p.add_argument("room", metavar="ROOM_DIR", help="scene folder (room.json + meshes/), e.g. from `millipcd room builtin`")
    p.add_argument("-o", "--output", required=True, help="output *.capture.h5")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--specular-only", action="store_true", help="keep only specular paths (no diffuse interaction, no wall crossed)")
    g.add_argument("--diffuse-only", action="store_true", help="keep only diffuse paths (a diffuse interaction, no wall crossed)")
    p.add_argument("--overwrite", action="store_true", help="start again instead of resuming an existing output")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the run's figures as JSON")
    p.defer(add_sim_options)   # SimConfig's module imports torch: only for this command
    p.set_defaults(func=run)


def add_sim_options(p) -> None:
    """The options of the ``sim.simulate.SimConfig`` fields (their defaults and help live there)."""
    from sim.simulate import SimConfig

    actions = add_config_options(p, SimConfig, "simulation settings (sim.simulate.SimConfig)", types=SIM_TYPES)
    p.set_defaults(_config_actions=actions)


def sim_config(args):
    """The SimConfig of the options; --specular-only and --diffuse-only select its path class
    (``SimConfig.paths``; --specular-only also spares the solver its diffuse interactions)."""
    from dataclasses import replace

    from sim.simulate import SimConfig

    cfg = config_from_args(args, SimConfig, args._config_actions)
    if args.specular_only:
        return replace(cfg, paths="specular", trace=replace(cfg.trace, diffuse=False))
    if args.diffuse_only:
        return replace(cfg, paths="diffuse")
    return cfg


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

    figures = simulate(args.room, args.output, sim_config(args), resume=not args.overwrite,
                       overwrite=args.overwrite, progress=not args.quiet)
    if args.json:
        print(json.dumps(figures))
    else:
        from millipcd.errors import plural

        print(f"{figures['path']}: {plural(figures['frames'], 'frame')} ({figures['frames_written']} simulated in "
              f"{figures['wall_s']:.1f} s, {figures['frames_per_s'] or 0:.1f} frames/s)")
    return 0
