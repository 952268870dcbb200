"""Where the peak and the median of a grid scan's range profiles come from: real capture against simulated.

For each capture given (``NAME=PATH`` of a ``.capture.h5``, e.g. the ``scan.capture.h5`` and ``sim.capture.h5``
that ``examples/real_grid_scan.sh OUT`` writes) it prints the ``millipcd.imaging.adcstats`` statistics
(median over frames), where the per-chirp peak sits (share of chirps whose range-profile maximum is in each
bin), the per-chirp peak level in given range windows, and, along range in ``--step`` m windows, the
median over chirps and channels of the per-chirp profile (its maximum in the window) and the median of the
coherent (loop-mean) profile (its median in the window) [dBFS]. Bins N/2..N-1 are listed at k * range_bin:
the ISK's complex 1x band holds positive beats up to fs (10.2 m for the grid); the top and the bottom of
the band are the IF filters' edges.

``--where R`` also images each capture over its whole grid in range, azimuth and elevation (the coherent
image of ``millipcd.imaging.aperture.image_aperture``, 2 deg steps, -70..70 deg in azimuth and -30..30 deg in
elevation, where the grid's 64 vertical positions lambda/2 apart are unambiguous) and says where the power
beyond ``R`` m sits: the strongest local maxima with their place in the office (the radar at
``scenes.grid_office.RADAR_IN_ROOM``), and whether that power is a copy of nearer returns. Two copies are
tested, each by the median image level at the source of the 0.5 % strongest far voxels against the median
of all voxels there: the **double trip** (radar -> target -> the radar's own mount -> target -> radar; its
path is twice the direct one at every position, so it images at 2 r with sin(az) and sin(el) doubled), and
the **mirror** in a wall plane x = X of the room frame (``--mirror``; a target's image seen through a
specular wall lies at 2 X - x). ``--figure PATH`` draws each capture's range-azimuth map (the maximum over
elevation) with the office model's walls along each azimuth. Ends with one JSON line.

    .venv/bin/python benchmarks/grid_profiles.py real=OUT/scan.capture.h5 sim=OUT/sim.capture.h5 [--step 0.25]
        [--where 4.4 --mirror 3.2 --figure where.png]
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


def image_rae(adc, poses, radar, ranges, az_deg, el_deg) -> np.ndarray:
    """float64 [Nr, Na, Ne]: the coherent image power of ``adc`` complex [F, L, T, R, N] over its whole
    aperture (``poses`` float [F, 4, 4]) at ``ranges`` [m] x ``az_deg`` x ``el_deg`` [deg]."""
    from millipcd.imaging.aperture import image_aperture
    from millipcd.imaging.grid import PolarGrid
    from millipcd.workflows.real_grid.recording import aperture_config

    grid = PolarGrid(np.asarray(ranges), np.deg2rad(az_deg), np.deg2rad(el_deg))
    return image_aperture(adc, poses, radar, aperture_config(), grid=grid).magnitude.astype(np.float64) ** 2


def to_xyz(rae) -> np.ndarray:
    """[..., 3] (range [m], azimuth [deg], elevation [deg]) -> [..., 3] radar-frame xyz [m]."""
    r, a, e = rae[..., 0], np.radians(rae[..., 1]), np.radians(rae[..., 2])
    return np.stack([r * np.cos(e) * np.cos(a), r * np.cos(e) * np.sin(a), r * np.sin(e)], -1)


def to_rae(xyz) -> np.ndarray:
    """[..., 3] radar-frame xyz [m] -> [..., 3] (range [m], azimuth [deg], elevation [deg])."""
    from millipcd.radar import spherical

    return np.stack(spherical(xyz), -1)


def double_trip_source(rae) -> np.ndarray:
    """[..., 3]: the direct (r, az, el) whose double trip images at ``rae`` (NaN where none can)."""
    s = np.sin(np.radians(rae[..., 1:])) / 2
    return np.concatenate([rae[..., :1] / 2, np.degrees(np.arcsin(s))], -1)


def mirror_source(rae, plane_x: float) -> np.ndarray:
    """[..., 3]: the (r, az, el) of the target whose image in the wall plane x = ``plane_x`` [m] (radar
    frame) lies at ``rae``."""
    p = to_xyz(rae)
    p[..., 0] = 2 * plane_x - p[..., 0]
    return to_rae(p)


def wall_range(polygon, origin, az_deg) -> np.ndarray:
    """float [Na]: horizontal distance [m] from ``origin`` [2] along each azimuth [deg] (from +x towards +y)
    to the first edge of ``polygon`` float [K, 2] (a closed room's floor outline; inf where none is hit)."""
    a, b = np.asarray(polygon, float), np.roll(np.asarray(polygon, float), -1, axis=0)     # edges a -> b
    o = np.asarray(origin, float)[:2]
    d = np.stack([np.cos(np.radians(az_deg)), np.sin(np.radians(az_deg))], -1)[:, None]    # [Na, 1, 2]
    e, w = b - a, a - o                                                                     # [K, 2]
    cross = lambda u, v: u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]  # noqa: E731
    den = cross(d, e)                                                                       # [Na, K]
    with np.errstate(divide="ignore", invalid="ignore"):
        t, u = cross(w, e) / den, cross(w, d) / den               # along the ray [m], along the edge [0, 1]
    hit = (np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
    return np.where(hit, t, np.inf).min(-1)


def where_figure(path, images: dict, r, az, far: float):
    """Range-azimuth maps (max over elevation, dB) of ``images`` with the office model's walls."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import scenes
    from scenes.grid_office import RADAR_IN_ROOM

    walls = wall_range(scenes.builtin("grid_scan_office").floor_polygon, RADAR_IN_ROOM, az)
    maps = {n: _db(p.max(-1)) for n, p in images.items()}
    top = max(float(m.max()) for m in maps.values())
    fig, axes = plt.subplots(1, len(maps), figsize=(4.6 * len(maps), 4.2), sharey=True)
    for ax, (name, m) in zip(np.atleast_1d(axes), maps.items()):
        im = ax.pcolormesh(az, r, m, vmin=top - 40, vmax=top, cmap="viridis", shading="auto")
        ax.plot(az, np.minimum(walls, r[-1]), "w--", lw=1, label="the office model's walls")
        ax.axhline(far, color="w", lw=0.6, ls=":")
        ax.set(title=name, xlabel="azimuth [deg] (+ left)")
        ax.invert_xaxis()                                  # left of the radar on the left, as the camera sees it
        ax.legend(loc="upper right", fontsize=7)
    np.atleast_1d(axes)[0].set_ylabel("range [m]")
    fig.colorbar(im, ax=axes, label="image power, max over elevation [dB]")
    fig.savefig(path, dpi=110)


def where_far(images: dict, r, az, el, far: float, mirror_x: float, top: int = 8) -> dict:
    """Per capture: the strongest local maxima beyond ``far`` m and the tests of the module docstring."""
    from scipy.interpolate import RegularGridInterpolator
    from scipy.ndimage import maximum_filter

    from scenes.grid_office import RADAR_IN_ROOM

    out = {}
    R, A, E = np.meshgrid(r[r >= far], az, el, indexing="ij")
    rae = np.stack([R, A, E], -1)
    for name, p in images.items():
        db = _db(p)
        peak = (db == maximum_filter(db, size=(5, 3, 3))) & (r >= far)[:, None, None]
        order = np.argsort(np.where(peak, db, -np.inf), axis=None)[::-1][:top]
        maxima = []
        for i, j, k in zip(*np.unravel_index(order, db.shape)):
            xyz = to_xyz(np.array([r[i], az[j], el[k]])) + np.asarray(RADAR_IN_ROOM)
            maxima.append({"r_m": round(float(r[i]), 2), "az_deg": float(az[j]), "el_deg": float(el[k]),
                           "db": round(float(db[i, j, k]), 1), "room_xyz_m": [round(float(v), 2) for v in xyz]})
        level = RegularGridInterpolator((r, az, el), db, bounds_error=False, fill_value=np.nan)
        farv = db[r >= far]
        strong = farv >= np.percentile(farv, 99.5)
        tests = {}
        for test, src in (("double_trip", double_trip_source(rae)), (f"mirror_x{mirror_x:g}",
                                                                       mirror_source(rae, mirror_x - RADAR_IN_ROOM[0]))):
            at = level(src)
            ok = np.isfinite(at)
            tests[test] = {"far_db": round(float(np.median(farv[strong & ok])), 1),
                           "source_db": round(float(np.median(at[strong & ok])), 1),
                           "all_sources_db": round(float(np.median(at[ok])), 1)}
        near = {f"{lo:g}-{hi:g}": round(float(_db(p[(r >= lo) & (r < hi)].mean())), 1)
                for lo, hi in zip(np.arange(1.0, r[-1], 0.5), np.arange(1.5, r[-1] + 0.5, 0.5))}
        out[name] = {"band_mean_db": near, "far_maxima": maxima, "copies": tests,
                     "near_max_db": round(float(db[r < far].max()), 1)}
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("captures", nargs="+", help="NAME=PATH of a .capture.h5")
    ap.add_argument("--step", type=float, default=0.25, help="range window of the profile listing [m]")
    ap.add_argument("--where", type=float, default=None, metavar="R",
                    help="also image the grid in 3-D and locate the power beyond R m (module docstring)")
    ap.add_argument("--mirror", type=float, default=3.2, help="the wall plane x [m, room frame] of --where")
    ap.add_argument("--figure", default=None, help="with --where: range-azimuth maps to this PNG")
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
    if args.where is not None:
        r = np.arange(1.0, 7.0, 0.04)
        az, el = np.arange(-70.0, 70.01, 2.0), np.arange(-30.0, 30.01, 2.0)
        from millipcd.capture import Capture

        images = {}
        for item in args.captures:
            with Capture(item.partition("=")[2]) as c:
                images[item.partition("=")[0]] = image_rae(np.asarray(c.adc[:]), np.asarray(c.world_T_radar),
                                                           c.radar, r, az, el)
        out["where"] = where = where_far(images, r, az, el, args.where, args.mirror)
        if args.figure:
            where_figure(args.figure, images, r, az, args.where)
            print(f"{args.figure}: range-azimuth maps")
        print("\ncoherent image over the grid, mean power per 0.5 m band [dB]: " + "; ".join(
            f"{n} " + " ".join(f"{k} {v}" for k, v in w["band_mean_db"].items()) for n, w in where.items()))
        for n, w in where.items():
            print(f"{n}: strongest local maxima beyond {args.where:g} m (nearer maximum {w['near_max_db']} dB):")
            for m in w["far_maxima"]:
                print(f"   r {m['r_m']:.2f} m  az {m['az_deg']:5.0f}  el {m['el_deg']:4.0f}  {m['db']:5.1f} dB  "
                      f"room xyz {m['room_xyz_m']}")
            print("   copies of nearer returns? " + "; ".join(
                f"{t}: strongest far voxels {c['far_db']} dB, their sources {c['source_db']} dB (all sources "
                f"{c['all_sources_db']})" for t, c in w["copies"].items()))
    out["wall_s"] = round(time.time() - t0, 1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
