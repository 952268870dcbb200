"""``millipcd info CAPTURE [--json]``: summary of a capture."""

from __future__ import annotations

import json


def register(sub):
    p = sub.add_parser("info", help="summary of a capture")
    p.add_argument("capture", help="a *.capture.h5 file")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def format_summary(s: dict) -> str:
    r = s["radar"]
    gt = s["ground_truth_points"]
    lines = [
        f"{s['path']}",
        f"  source        {s['source']} (format version {s['format_version']})",
        f"  frames        {s['frames']} over {s['duration_s']:.3f} s"
        + (f" ({s['frame_rate_hz']:.2f} frames/s)" if s["frame_rate_hz"] else ""),
        f"  adc           complex64 {s['adc_shape']} (frame, loop, tx, rx, sample)",
        f"  trajectory    {s['path_length_m']:.3f} m",
        f"  ground truth  {'none' if gt is None else f'{gt} points'}",
        f"  radar         {r['name'] or '(unnamed)'}: {r['start_frequency_ghz']:.3f} GHz start, "
        f"{r['slope_mhz_per_us']:.3f} MHz/us, {r['sample_rate_msps']:.3f} Msps x {r['samples']} samples, "
        f"{r['loops']} loops, {r['tx']} TX x {r['rx']} RX",
        f"                {r['bandwidth_ghz']:.3f} GHz sampled: {r['range_resolution_m'] * 100:.2f} cm range resolution, "
        f"{r['max_range_m']:.2f} m max range, {r['frame_period_ms']:.2f} ms frame period",
    ]
    if s["sim_datasets"]:
        lines.append(f"  sim/          {', '.join(s['sim_datasets'])}")
    if s["provenance"]:
        text = json.dumps(s["provenance"], sort_keys=True)
        lines.append(f"  provenance    {text if len(text) <= 300 else text[:299] + '…'}"
                     + ("" if len(text) <= 300 else f" ({len(text)} characters; all of it: --json)"))
    return "\n".join(lines)


def run(args):
    from millipcd.capture import Capture

    with Capture.open(args.capture) as cap:
        s = cap.summary()
    print(json.dumps(s, indent=2) if args.json else format_summary(s))
