"""``millipcd image CAPTURE -o OUT.ply [--mode frame|world] [--frames A:B]``: backprojection -> coarse cloud."""

from __future__ import annotations

import json
import sys

from millipcd.cli.config_options import hidden_alias
from millipcd.cli.types import frame_slice, torch_device


def register(sub):
    p = sub.add_parser("image", help="backprojection of a capture into a coarse point cloud (PLY)")
    p.add_argument("capture", help="a *.capture.h5 file")
    p.add_argument("-o", "--output", required=True,
                   help="output .ply, .pcd, .npz or .csv by extension (xyz, intensity, snr_db, frame|hits)")
    p.add_argument("--mode", choices=["frame", "world"], default="frame",
                   help="frame: per-frame detection merged (the paper's); world: accumulate in a world grid")
    p.add_argument("--frames", type=frame_slice, default=None, metavar="A:B",
                   help="frame range, Python slice syntax (default: all)")
    p.add_argument("--imaging-config", metavar="JSON", default=None,
                   help="JSON file with ImagingConfig fields to override")
    hidden_alias(p, "--config", "--imaging-config")   # --config names the TI configuration elsewhere
    p.add_argument("--device", type=torch_device, default="cpu", help="torch device (cpu, cuda; default cpu)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    hidden_alias(p, "--no-progress", "--quiet")
    p.set_defaults(func=run)


def run(args):
    from millipcd.imaging import ImagingConfig
    from millipcd.imaging.pipeline import timed_image_capture
    from millipcd.pointcloud import cloud_format

    cloud_format(args.output)   # a wrong extension is an error before any work

    cfg = ImagingConfig() if args.imaging_config is None else read_config(args.imaging_config)
    cloud, seconds = timed_image_capture(args.capture, mode=args.mode, frames=args.frames, config=cfg,
                                         device=args.device, progress=not args.quiet,
                                         log=lambda m: print(f"millipcd image: warning: {m}", file=sys.stderr))
    cloud.save(args.output)
    from millipcd.errors import plural

    frames = len(set(cloud.frame.tolist())) if args.mode == "frame" else None
    print(f"{args.output}: {plural(len(cloud), 'point')} ({args.mode} mode"
          + (f", from {plural(frames, 'frame')}" if frames is not None else "") + f") in {seconds:.2f} s")


def read_config(path):
    """ImagingConfig of a JSON file of field overrides; every problem is one InputError naming the file."""
    import dataclasses

    from millipcd.errors import InputError, read_text
    from millipcd.imaging import ImagingConfig

    text = read_text(path, "JSON file")
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not JSON ({e})") from None
    if not isinstance(d, dict):
        raise InputError(f"{path}: expected a JSON object of ImagingConfig fields, got {type(d).__name__}")
    names = [f.name for f in dataclasses.fields(ImagingConfig)]
    unknown = sorted(set(d) - set(names))
    if unknown:
        raise InputError(f"{path}: unknown ImagingConfig fields {unknown} (fields: {', '.join(names)})")
    try:
        return ImagingConfig.from_dict({**ImagingConfig().to_dict(), **d})
    except (TypeError, ValueError) as e:
        raise InputError(f"{path}: {e}") from None
