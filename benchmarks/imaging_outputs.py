"""What two versions of the imaging code make of the same inputs: a dump of one version's outputs, and the
comparison of two dumps (e.g. main against a branch, each run with its own checkout first on PYTHONPATH).

``dump`` images, with the code on ``PYTHONPATH``: the cases of tests/millipcd/test_imaging.py through
``Backprojector`` (a 6-pose box room, three reflectors, pure noise; five ImagingConfigs; ``image_detect``'s
mask and the points' magnitude and SNR, the float32 and float64 images) and a 24-frame moving capture through
``image_capture`` (frame and world modes); with ``--grid CAPTURE`` (a ``hw import-grid`` capture) also
``image_aperture`` with ``real_grid.aperture_config()`` and its points at 30 dB (``hw grid-scan``'s) and at 20 dB.
``compare`` prints, for the Backprojector, which arrays differ and, for the aperture image, its largest
magnitude change relative to the peak and the points: counts, common voxels, largest nearest distances.
Ends with one JSON line.

    PYTHONPATH=/path/to/main python benchmarks/imaging_outputs.py dump runs/old.npz --grid runs/g.capture.h5
    PYTHONPATH=$PWD python benchmarks/imaging_outputs.py dump runs/new.npz --grid runs/g.capture.h5
    python benchmarks/imaging_outputs.py compare runs/old.npz runs/new.npz
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402

CONFIGS = {"default": {}, "paper": {"amplitude": "paper"}, "none": {"amplitude": "none"},
           "notaper": {"array_taper": "none"}, "first_rect": {"loops": "first", "window": "rect", "pad": 2}}


def _trajectory(n=24):
    from millipcd.testing.synthetic import look_at

    s = np.linspace(0, 1, n)
    return np.stack([look_at([0.2 + 0.8 * t, -0.5 + t, 1.2 + 0.1 * np.sin(3 * t)], [4.0, 0.3 * np.cos(2 * t), 1.0])
                     for t in s])


def dump(out, grid=None) -> dict:
    """Write the outputs named in the module docstring to ``out`` (.npz); returns the aperture's timing."""
    from millipcd.imaging import Backprojector, ImagingConfig, image_capture
    from millipcd.radar import IWR6843ISK
    from millipcd.testing.synthetic import box_room_reflectors, look_at, point_target_adc, write_point_target_capture

    radar = IWR6843ISK.replace(num_loops=2)
    poses = np.stack([look_at([0.5 + 0.1 * i, 2.0, 1.3], [5.0, 2.0 + 0.1 * i, 1.3]) for i in range(6)])
    rng = np.random.default_rng(0)
    cases = {"room": point_target_adc(radar, box_room_reflectors((5.0, 4.0, 3.0), spacing=0.4, seed=0), poses,
                                      noise_std=1e-4, seed=0),
             "targets": point_target_adc(radar, [[3.0, 0.8, 0.3], [5.0, -1.5, -0.4], [1.5, 0.1, -0.2]], np.eye(4),
                                         noise_std=1e-3, seed=2),
             "noise": (rng.standard_normal((8,) + radar.frame_shape)
                       + 1j * rng.standard_normal((8,) + radar.frame_shape)).astype(np.complex64)}
    res = {}
    for cname, kw in CONFIGS.items():
        bp = Backprojector(radar, ImagingConfig(**kw))
        for dname, adc in cases.items():
            mag, snr, keep = bp.image_detect(adc)
            m64, s64 = bp.image(adc, exact=True)
            res.update({f"bp/{cname}/{dname}/keep": keep.numpy(), f"bp/{cname}/{dname}/mag": mag[keep].numpy(),
                        f"bp/{cname}/{dname}/snr": snr[keep].numpy(), f"bp/{cname}/{dname}/mag64": m64.numpy(),
                        f"bp/{cname}/{dname}/keep64": bp.detect(m64, s64).numpy(),
                        f"bp/{cname}/{dname}/mag32": bp.image(adc)[0].numpy()})
    targets = np.array([[4.0, 0.6, 1.3], [5.5, -1.0, 0.9], [3.0, -0.8, 1.1], [6.0, 1.2, 1.5]])
    with tempfile.TemporaryDirectory() as tmp:
        p = write_point_target_capture(Path(tmp) / "m.capture.h5", radar, targets, _trajectory(), noise_std=1e-3,
                                       seed=4)
        for mode in ("frame", "world"):
            res[f"bp/moving/{mode}/xyz"] = image_capture(p, mode=mode, progress=False).xyz
    info = {}
    if grid is not None:
        from millipcd.capture import Capture
        from millipcd.imaging.aperture import image_aperture
        from millipcd.workflows.real_grid import COARSE_DYNAMIC_RANGE_DB, aperture_config

        cfg = aperture_config()
        with Capture(grid) as cap:
            adc, world_T_radar, grid_radar = cap.adc[:], np.asarray(cap.world_T_radar), cap.radar
        t0 = time.perf_counter()
        im = image_aperture(adc, world_T_radar, grid_radar, cfg)
        info["aperture_s"] = round(time.perf_counter() - t0, 1)
        res["ap/mag"] = im.magnitude
        for name, c in (("30dB", cfg.replace(dynamic_range_db=COARSE_DYNAMIC_RANGE_DB)), ("20dB", cfg)):
            res[f"ap/{name}/keep"] = im.detect(c)
            res[f"ap/{name}/xyz"] = im.points(c).xyz
    np.savez_compressed(out, **res)
    return info


def compare(a_path, b_path) -> dict:
    """Differences between two dumps (see the module docstring)."""
    from scipy.spatial import cKDTree

    a, b = np.load(a_path), np.load(b_path)
    keys = [k for k in a.files if k.startswith("bp/")]
    differ = [k for k in keys if k not in b.files or not np.array_equal(a[k], b[k])]
    for k in differ:
        print(f"differs: {k}")
    out = {"backprojector_arrays": len(keys), "backprojector_differing": len(differ)}
    print(f"Backprojector: {len(differ)} of {len(keys)} arrays differ")
    if "ap/mag" in a.files and "ap/mag" in b.files:
        out["aperture_mag_change"] = float(np.abs(a["ap/mag"] - b["ap/mag"]).max() / a["ap/mag"].max())
        print(f"aperture image: largest magnitude change {out['aperture_mag_change']:.3g} of the peak")
        for name in ("30dB", "20dB"):
            ka, kb, xa, xb = a[f"ap/{name}/keep"], b[f"ap/{name}/keep"], a[f"ap/{name}/xyz"], b[f"ap/{name}/xyz"]
            r = {"points": [int(len(xa)), int(len(xb))], "common": int((ka & kb).sum()),
                 "a_to_b_max_m": float(cKDTree(xb).query(xa)[0].max()) if len(xa) and len(xb) else None,
                 "b_to_a_max_m": float(cKDTree(xa).query(xb)[0].max()) if len(xa) and len(xb) else None}
            out[f"aperture_{name}"] = r
            print(f"aperture points at {name}: {r['points'][0]} -> {r['points'][1]}, {r['common']} voxels in common, "
                  f"nearest a->b at most {r['a_to_b_max_m']} m, b->a {r['b_to_a_max_m']} m")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump")
    d.add_argument("out")
    d.add_argument("--grid", help="a hw import-grid capture to image with image_aperture")
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    args = ap.parse_args(argv)
    result = dump(args.out, args.grid) if args.cmd == "dump" else compare(args.a, args.b)
    print(json.dumps({"benchmark": f"imaging_outputs_{args.cmd}", "machine": machine(), **result}))


if __name__ == "__main__":
    main()
