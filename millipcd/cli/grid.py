"""``millipcd hw import-grid`` and ``millipcd hw grid-scan``: folder-per-position recordings (a radar moved
over a grid or along a posed trajectory), registered under ``hw`` by ``millipcd/cli/hw.py``.

    hw import-grid FOLDER -o OUT.capture.h5 [--config CFG] [--chirp-order interleaved|blocked]
                   [--step-h M] [--step-v M] [--positions HxS] [--cloud PLY]
    hw import-grid FOLDER -o OUT.capture.h5 --pose-file TUM [--config CFG] [--chirp-order ...]
    hw grid-scan CAPTURE -o OUT [--recording DIR] [--no-sim] [--no-network]
"""

from __future__ import annotations

import argparse
import json
import sys

from millipcd.cli.config_options import hidden_alias
from millipcd.cli.types import nonneg_float, positive_int


# the options of a grid recording, which a pose file replaces: {flag: namespace attribute}
GRID_ONLY = {"--step-h": "step_h", "--step-v": "step_v", "--positions": "positions", "--cloud": "cloud"}


def register_hw(hw) -> None:
    from hardware.grid import CHIRP_ORDERS, GRID_DEFAULTS

    q = hw.add_parser("import-grid", help="one adc_data.bin per radar position (a grid or a TUM pose file) -> capture")
    q.add_argument("folder", help="recording folder: FOLDER/<h>/<s>/adc_data.bin, or any layout with --pose-file")
    q.add_argument("-o", "--output", required=True, help="output *.capture.h5")
    q.add_argument("--config", help=f"TI .cfg or mmWave Studio *.mmwave.json (default: {GRID_DEFAULTS['config'].name}, "
                   "the profile of iwr6843isk_sar_grid_zhuoming34)")
    q.add_argument("--chirp-order", choices=CHIRP_ORDERS, help="how the TX take turns within a file: 'interleaved' "
                   "(chirp c = loop * n_tx + tx; default, measured for that recording) or 'blocked' (all chirps of "
                   "one TX, then the next)")
    q.add_argument("--step-h", type=nonneg_float, help=f"horizontal step between stops [m] (default "
                   f"{GRID_DEFAULTS['step_h'] * 1e3:.2f} mm)")
    q.add_argument("--step-v", type=nonneg_float, help=f"vertical step between positions [m] (default "
                   f"{GRID_DEFAULTS['step_v'] * 1e3:.3f} mm)")
    q.add_argument("--positions", type=_positions, metavar="HxS", help="keep only the centre H stops and S vertical positions")
    q.add_argument("--pose-file", metavar="TUM", help="TUM file 't x y z qx qy qz qw', one radar pose per "
                   f"adc_data.bin in natural order (instead of a grid; {', '.join(GRID_ONLY)} do not apply)")
    hidden_alias(q, "--poses", "--pose-file")
    q.add_argument("--cloud", help="ground-truth points (PLY) in the capture's world frame")
    q.add_argument("--overwrite", action="store_true")
    q.set_defaults(func=run_import_grid)

    q = hw.add_parser("grid-scan", help="a grid capture end to end: aperture image, depth-camera ground truth, "
                      "network, simulation of the scene, compare.png and metrics.json")
    q.add_argument("capture", help="capture made by hw import-grid")
    q.add_argument("-o", "--output", required=True, help="output folder")
    q.add_argument("--recording", help="the recording folder holding depth/depth000001.mat (default: "
                   "../shared/testdata/real_captures/iwr6843isk_sar_grid_zhuoming34 next to the checkout)")
    q.add_argument("--checkpoint", help="network weights (default: the shipped ones)")
    q.add_argument("--no-sim", action="store_true", help="skip the simulation of the scene")
    q.add_argument("--no-network", action="store_true", help="skip the network")
    q.add_argument("--rays", type=positive_int, default=20_000, help="rays per trace of the simulation (default 20000)")
    q.add_argument("--quiet", action="store_true", help="no progress lines")
    q.set_defaults(func=run_grid_scan)


def _positions(text: str) -> tuple[int, int]:
    """``HxS`` (integers >= 1) -> (H, S); argparse names the option in its error."""
    try:
        h, s = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected HxS, e.g. 3x16, got {text!r}") from None
    if h < 1 or s < 1:
        raise argparse.ArgumentTypeError(f"expected HxS with H, S >= 1, got {text!r}")
    return h, s


def run_import_grid(args):
    log = lambda m: print(m, file=sys.stderr)  # noqa: E731
    if args.pose_file:
        from hardware.grid import GRID_DEFAULTS, import_positions
        from millipcd.errors import InputError

        ignored = [flag for flag, name in GRID_ONLY.items() if getattr(args, name) is not None]
        if ignored:
            raise InputError(f"{' and '.join(ignored)}: not used with --pose-file {args.pose_file} (the pose file "
                             "replaces the grid and no ground truth is read); leave "
                             f"{'it' if len(ignored) == 1 else 'them'} out")
        report = import_positions(args.folder, args.pose_file, args.output, args.config or GRID_DEFAULTS["config"],
                                  args.chirp_order or "interleaved", overwrite=args.overwrite, log=log)
    else:
        from hardware.grid import import_grid

        cloud = None
        if args.cloud:
            from hardware.importer import read_cloud

            cloud = read_cloud(args.cloud)
        report = import_grid(args.folder, args.output, config=args.config, chirp_order=args.chirp_order,
                             step_h=args.step_h, step_v=args.step_v, positions=args.positions,
                             cloud=cloud, overwrite=args.overwrite, log=log)
    print(json.dumps(report))
    return 0


def run_grid_scan(args):
    from millipcd.workflows.real_grid import run_grid_scan as run

    metrics = run(args.capture, args.output, recording=args.recording, checkpoint=args.checkpoint,
                  simulate=not args.no_sim, network=not args.no_network, rays=args.rays,
                  echo=(lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr)))
    print(json.dumps({k: metrics[k] for k in ("coarse", "dense") if k in metrics}))
    return 0
