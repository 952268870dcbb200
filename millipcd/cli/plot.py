"""``millipcd plot CAPTURE -o OUT.png [--frame N] [--kind range|doppler|azimuth|all]``: the radar views of one
frame, as TI's demo visualizer shows them (library: :mod:`millipcd.radar_views`)."""

from __future__ import annotations

import json
from pathlib import Path

from millipcd.cli.types import positive_float

PICTURES = (".png", ".pdf", ".svg")


def register(sub):
    p = sub.add_parser("plot", help="range profile, range-Doppler and range-azimuth views of one frame (PNG)")
    p.add_argument("capture", help="a *.capture.h5 file (simulated or imported)")
    p.add_argument("-o", "--output", default=None, metavar="OUT.png",
                   help="picture to write, .png, .pdf or .svg (default: next to CAPTURE, <name>.frameN.png)")
    p.add_argument("--frame", type=int, default=0, metavar="N", help="frame index, negative from the end (default 0)")
    p.add_argument("--kind", choices=("range", "doppler", "azimuth", "all"), default="all",
                   help="range profile, range-Doppler, range-azimuth, or all three with the settings (default all)")
    p.add_argument("--max-range", type=positive_float, default=None, metavar="M",
                   help="range shown [m] (default: the radar's unambiguous range)")
    p.add_argument("--json", action="store_true", help="print the frame's figures as JSON")
    p.set_defaults(func=run)


def run(args):
    import matplotlib.pyplot as plt

    from millipcd.radar_views import plot_capture

    capture = Path(args.capture)
    out = Path(args.output) if args.output else capture.with_name(
        capture.name.removesuffix(".h5").removesuffix(".capture") + f".frame{args.frame}.png")
    if out.suffix.lower() not in PICTURES:
        raise ValueError(f"{out}: unknown picture extension {out.suffix or '(none)'!r} (expected {', '.join(PICTURES)})")
    fig, v = plot_capture(capture, frame=args.frame, kind=args.kind, path=out, max_range=args.max_range)
    plt.close(fig)
    beyond = v.leakage_m + 2 * (v.ranges[1] - v.ranges[0])
    r_pk, p_pk = v.peak("range", min_range=beyond)
    figures = {"output": str(out), "frame": v.frame, "range_peak_m": r_pk, "range_peak_dbfs": p_pk,
               "doppler_peak": v.peak("doppler", min_range=beyond),
               "azimuth_peak": v.peak("azimuth", min_range=beyond),
               "leakage_dbfs": v.leakage_dbfs, "leakage_m": v.leakage_m, "noise_floor_dbfs": v.noise_floor_dbfs}
    if args.json:
        print(json.dumps(figures))
        return 0
    floor = "" if v.noise_floor_dbfs is None else f", noise floor {v.noise_floor_dbfs:.1f} dBFS"
    print(f"{out}: frame {v.frame} ({args.kind}); strongest range {r_pk:.3f} m ({p_pk:.1f} dBFS), leakage "
          f"{v.leakage_dbfs:.1f} dBFS at {v.leakage_m:.3f} m{floor}")
    return 0
