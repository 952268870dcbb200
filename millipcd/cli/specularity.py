"""``millipcd specularity ROOM_DIR -o DIR``: what specular, diffuse and through-wall returns put in the coarse
cloud (``millipcd.workflows.specularity``)."""

from __future__ import annotations

from millipcd.cli.types import nonneg_int, positive_float


def register(sub):
    p = sub.add_parser("specularity", help="simulate one scan with each class of paths and compare their point clouds",
                       description="Simulate the same scan of ROOM_DIR four times (specular-only, diffuse-only, "
                                   "through-wall-only and all paths), image each, and write report.md, "
                                   "specularity.json and specularity.png to DIR: points per frame, per visible wall, "
                                   "outside the room, ghosts by bounce order, path power shares.")
    p.add_argument("room", metavar="ROOM_DIR", help="scene folder (room.json + meshes/), e.g. from `millipcd room builtin`")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    p.add_argument("--seconds", type=positive_float, default=4.0, help="scan duration [s] (default 4)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed of trajectory, tracing and noise (default 0)")
    p.add_argument("--wall", type=nonneg_int, default=None, metavar="N",
                   help="scan facing wall N (floor-polygon edge; 1 = east in the built-in rectangular rooms) "
                        "instead of a free-hand walk")
    p.add_argument("--ideal-receiver", action="store_true",
                   help="no receiver impairments (leakage, static floor, DC, I/Q image; symmetric antenna pattern): "
                        "every point then comes from the paths alone")
    p.add_argument("--quiet", action="store_true", help="no progress bars (stage lines only)")
    p.set_defaults(func=run)


def run(args):
    from millipcd.workflows.specularity import run_specularity

    run_specularity(args.room, args.output, seconds=args.seconds, seed=args.seed, scan_wall=args.wall,
                    progress=not args.quiet, ideal_receiver=args.ideal_receiver)
    return 0
