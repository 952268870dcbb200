"""``millipcd reconstruct CAPTURE [--checkpoint C] [--keep-threshold T] [--layout] [--floor-height Z]
[--network-only] [--cull-occluded] [--even CELL] -o OUT.ply``: imaging -> patches -> network -> fused cloud with the coarse points it left
unexplained (-> the floor plane, :mod:`millipcd.layout`, with --layout)."""

from __future__ import annotations

import argparse

from millipcd.cli.types import nonneg_int, open_fraction, positive_float, positive_int, torch_device


def register(sub):
    p = sub.add_parser("reconstruct", help="dense point cloud of a whole scan (shipped weights by default)")
    p.add_argument("capture", help="a *.capture.h5 file")
    p.add_argument("-o", "--output", required=True, help="output .ply, .pcd, .npz or .csv (by extension)")
    p.add_argument("--checkpoint", default=None, help="model checkpoint (default: the shipped weights)")
    p.add_argument("--poses", type=positive_int, default=None, help="frames per patch (default: the checkpoint's dataset's)")
    p.add_argument("--device", type=torch_device, default="cpu", help="torch device (default cpu)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="(default 0)")
    p.add_argument("--keep-threshold", type=open_fraction, default=None, metavar="T",
                   help="local decoder: keep the children of the coarse points scoring at least T (default: the "
                        "checkpoint's; lower gives recall, higher precision; the model card has the trade-off)")
    p.add_argument("--layout", action=argparse.BooleanOptionalAction, default=None,
                   help="add the floor plane where the poses saw floor but the network drew none (docs/layout.md; "
                        "default off: on held-out rooms it lifts floor recall but costs precision)")
    p.add_argument("--network-only", action="store_true",
                   help="leave out the coarse points lying more than 0.5 m from every point the network drew "
                        "(kept by default: where the network drew nothing, the radar's detection is the evidence)")
    p.add_argument("--floor-height", type=float, default=None, metavar="Z",
                   help="known floor height [m, world z], e.g. a phone's AR floor plane; turns --layout on "
                        "(default: estimated from the path's height)")
    p.add_argument("--cull-occluded", action="store_true",
                   help="drop the points lying more than 0.3 m behind the first surface the cloud draws in their "
                        "direction from every radar position (returns from behind surfaces; the model card's figures)")
    p.add_argument("--even", type=positive_float, default=None, metavar="CELL",
                   help="an even density: one point per CELL m cube (each patch's input thinned to 2 CELL first); "
                        "for consumers that weigh every point alike; costs F-score (the model card's trade-off)")
    p.set_defaults(func=run)


def run(args):
    import time

    from millipcd.pointcloud import cloud_format
    from millipcd.reconstruct import CullConfig, FuseConfig, reconstruct_with_checkpoint

    cloud_format(args.output)   # a wrong extension is an error before any work
    if args.floor_height is not None and args.layout is False:
        raise ValueError("--floor-height is for the layout stage; drop --no-layout")
    args.layout = bool(args.layout) or args.floor_height is not None
    fuse = FuseConfig(keep_coarse_beyond=None) if args.network_only else FuseConfig()
    t0 = time.perf_counter()
    cloud, info = reconstruct_with_checkpoint(args.capture, args.checkpoint, poses=args.poses,
                                              keep_threshold=args.keep_threshold, device=args.device, seed=args.seed,
                                              layout=args.layout, floor_height=args.floor_height, fuse=fuse,
                                              even=args.even, cull=CullConfig() if args.cull_occluded else None)
    cloud.save(args.output)
    from millipcd.errors import plural

    print(f"{args.output}: {plural(info['dense_points'], 'point')} from {plural(info['patches'], 'patch', 'patches')} "
          f"of {plural(info['patch_poses'], 'frame')} ({plural(info['coarse_points'], 'coarse point')}) in {time.perf_counter() - t0:.1f} s")
    if "layout" in info:
        lay = info["layout"]
        print(f"layout: floor z {lay.get('floor_z')} m ({lay.get('floor_cue')}), {lay['floor_points']} points; "
              f"ceiling z {lay.get('ceiling_z')} m ({lay.get('ceiling_cue')}), {lay['ceiling_points']} points")

