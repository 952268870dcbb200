"""``millipcd view FILE... [-o OUT.png] [--html OUT.html] [--rrd OUT.rrd]``: picture (and interactive page, or
rerun recording) of point cloud files and captures. A capture shows its ground truth (if stored), its coarse
backprojection cloud and its trajectory."""

from __future__ import annotations

from millipcd.cli.config_options import hidden_alias
from millipcd.cli.types import frame_slice


def register(sub):
    p = sub.add_parser("view", help="render PLY files or captures to a PNG (and a self-contained HTML viewer)")
    p.add_argument("files", nargs="+", metavar="FILE",
                   help="a .ply point cloud or a .capture.h5; several are shown side by side, first frames the view")
    p.add_argument("-o", "--output", default=None, metavar="OUT.png",
                   help="picture to write (default: next to the first FILE, extension replaced by .png)")
    p.add_argument("--html", default=None, metavar="OUT.html", help="also write an interactive WebGL page")
    p.add_argument("--rrd", default=None, metavar="OUT.rrd",
                   help="write a rerun recording instead (with -o or --html: as well): a capture's poses, per-frame "
                        "coarse points and range profiles on a timeline, its ground truth, and every cloud FILE "
                        "(needs millipcd[rerun])")
    p.add_argument("--frames", type=frame_slice, default=None, metavar="A:B", help="captures: frames to image (Python slice)")
    p.add_argument("--no-image", action="store_true", help="captures: skip backprojection (ground truth + path)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    hidden_alias(p, "--no-progress", "--quiet")
    p.set_defaults(func=run)


def run(args):
    from millipcd.view import view_files

    if args.rrd:
        from millipcd.rerun_log import write_rrd

        logged = write_rrd(args.files, args.rrd, frames=args.frames, image=not args.no_image,
                           progress=not args.quiet)
        print(f"{args.rrd}: " + ", ".join(f"{k} ({v:,})" for k, v in logged.items())
              + f" (open it with: rerun {args.rrd})")
        if not (args.output or args.html):
            return 0

    png, html, clouds = view_files(args.files, png=args.output, html_path=args.html, frames=args.frames,
                                   image=not args.no_image, progress=not args.quiet)
    summary = ", ".join(f"{name} ({len(xyz):,} point{'s' if len(xyz) != 1 else ''})" for name, xyz in clouds.items())
    print(f"{png}" + (f" and {html}" if html else "") + f": {summary}")
