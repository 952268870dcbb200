"""Where the peak and the median of a grid scan's range profiles come from: real capture against simulated.

For each capture given (``NAME=PATH`` of a ``.capture.h5``, e.g. the ``scan.capture.h5`` and ``sim.capture.h5``
that ``examples/real_grid_scan.sh OUT`` writes) it prints the ``millipcd.imaging.adcstats`` statistics
(median over frames), where the per-chirp peak sits (share of chirps whose range-profile maximum is in each
bin), the per-chirp peak level in given range windows, and, along range in ``--step`` m windows, the
median over chirps and channels of the per-chirp profile (its maximum in the window) and the median of the
coherent (loop-mean) profile (its median in the window) [dBFS]. Bins N/2..N-1 are listed at k * range_bin:
the ISK's complex 1x band holds positive beats up to fs (10.2 m for the grid); the top and the bottom of
the band are the IF filters' edges. Ends with one JSON line.

    .venv/bin/python benchmarks/grid_profiles.py real=OUT/scan.capture.h5 sim=OUT/sim.capture.h5 [--step 0.25]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402

WINDOWS = {"chair 1.60-1.88 m": (1.60, 1.88), "tv 3.04-3.32 m": (3.04, 3.32)}


def _db(p):
    return 10 * np.log10(np.maximum(p, 1e-30))


def profiles(path) -> dict:
    """Statistics and profiles of one capture (see the module docstring)."""
    from millipcd.capture import Capture
    from millipcd.imaging import adcstats

    with Capture(path) as c:
        x = np.asarray(c.adc[:])                                     # complex [F, L, T, R, N] counts
        rb = float(c.radar.range_bin)
    stats = [adcstats.all_stats(f) for f in x]
    per = np.abs(adcstats.range_spectrum(x)) ** 2                    # [F, L, T, R, N] FS^2
    n = per.shape[-1]
    per = per.reshape(-1, n)
    coh = np.stack([adcstats.coherent_profile(f) for f in x]).reshape(-1, n)
    hist = np.bincount(per.argmax(-1), minlength=n) / len(per)
    window = {}
    for name, (lo, hi) in WINDOWS.items():
        k = np.arange(int(np.ceil(lo / rb)), int(np.floor(hi / rb)) + 1)
        window[name] = float(np.median(_db(per[:, k].max(-1))))
    return {"frames": int(len(x)), "range_bin": rb, "bins": n,
            "stats": {k: float(np.median([s[k] for s in stats])) for k in stats[0]},
            "peak_bins": {f"{k * rb:.2f}": round(float(hist[k]), 3) for k in np.argsort(hist)[::-1][:4] if hist[k] > 0},
            "peak_dbfs_in": window,
            "per_chirp_median": np.median(per, 0), "coherent_median": np.median(coh, 0)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("captures", nargs="+", help="NAME=PATH of a .capture.h5")
    ap.add_argument("--step", type=float, default=0.25, help="range window of the profile listing [m]")
    args = ap.parse_args()
    t0 = time.time()
    print("machine:", json.dumps(machine()))
    res = {}
    for item in args.captures:
        name, _, path = item.partition("=")
        res[name] = profiles(path)
    names = list(res)
    print(f"{'statistic':26s}" + "".join(f"{n:>12s}" for n in names))
    for k in res[names[0]]["stats"]:
        print(f"{k:26s}" + "".join(f"{res[n]['stats'][k]:12.2f}" for n in names))
    for n in names:
        print(f"{n}: per-chirp peak at [m]: share {res[n]['peak_bins']}; per-chirp peak level [dBFS] "
              + ", ".join(f"{w} {v:.1f}" for w, v in res[n]["peak_dbfs_in"].items()))
    rb, nb = res[names[0]]["range_bin"], res[names[0]]["bins"]
    print("\nrange [m]  per-chirp median profile, max in window [dBFS] | coherent median profile, median in window")
    rows = []
    for lo in np.arange(0.0, nb * rb, args.step):
        k = np.arange(nb)[(np.arange(nb) * rb >= lo) & (np.arange(nb) * rb < lo + args.step)]
        if not len(k):
            continue
        a = [float(_db(res[n]["per_chirp_median"][k].max())) for n in names]
        b = [float(_db(np.median(res[n]["coherent_median"][k]))) for n in names]
        rows.append({"from_m": round(float(lo), 3), "per_chirp": [round(v, 1) for v in a],
                     "coherent": [round(v, 1) for v in b]})
        print(f"{lo:9.2f}  " + "".join(f"{v:9.1f}" for v in a) + "   |" + "".join(f"{v:9.1f}" for v in b))
    out = {n: {k: v for k, v in r.items() if k not in ("per_chirp_median", "coherent_median")} for n, r in res.items()}
    out["profile"] = {"names": names, "rows": rows}
    out["wall_s"] = round(time.time() - t0, 1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
