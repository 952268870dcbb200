"""Where the grid office's power sits in elevation, real against simulated: does the floor return?

The 64 vertical positions of one stop of the grid recording form a vertical synthetic aperture, so the
coherent image (``millipcd.imaging.aperture.image_aperture``) resolves elevation (1.2 deg at -3 dB with the
Hann taper, a point target's image). The radar moves lambda/2 between positions and the path is two-way, so
the aperture's phase steps 2 pi sin(el): directions whose sin(el) differ by 1 image onto each other, and only
-30..30 deg is unambiguous. The floor ahead-below (at el_f = -asin(h / r) for a radar h above it) images at
el_f itself when el_f >= -30 deg and at asin(sin(el_f) + 1) when it lies steeper. This benchmark images the
real capture and the simulated office (``grid_points.simulate``, the default path set of ``simulate_grid``, at
the same 64 positions) on -30..30 deg in elevation and -20..20 deg in azimuth and prints, per range band, the
mean image power at the floor's image (within 3 deg of it) and over the rest of the band's directions, real
and simulated [dB, arbitrary units of the image, the same for both]. ``--variants`` as in ``grid_points.py``
(e.g. ``base,floor_sigma_0.9``). Writes ``--figure`` (range-elevation maps with the floor's image drawn) if
given. Ends with one JSON line.

    .venv/bin/python benchmarks/grid_elevation.py [--stop 2] [--variants base] [--figure elevation.png]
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
from grid_points import simulate  # noqa: E402
from real_vs_sim import real_grid_capture  # noqa: E402

BANDS = (0.5, 0.9, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0)   # [m]
WINDOW_DEG = 3.0


def floor_image_deg(r, height: float) -> np.ndarray:
    """float [N]: where the floor at range ``r`` [N] m, ``height`` m below the radar, images in elevation
    [deg] (its aliased direction beyond -30 deg); NaN where the floor is further than ``r`` below."""
    s = -height / np.asarray(r, dtype=np.float64)
    s = np.where(s < -1, np.nan, s)
    return np.degrees(np.arcsin(np.where(s < -0.5, s + 1, s)))


def image_db(adc, poses, radar, ranges) -> tuple[np.ndarray, np.ndarray]:
    """(power dB [Nr, Ne] mean over azimuth, elevations deg [Ne]) of the coherent image of ``adc``."""
    from millipcd.imaging.aperture import image_aperture
    from millipcd.imaging.grid import PolarGrid
    from millipcd.workflows.real_grid.recording import aperture_config

    el = np.arange(-30.0, 30.01, 1.0)
    grid = PolarGrid(ranges, np.deg2rad(np.arange(-20.0, 20.01, 5.0)), np.deg2rad(el))
    im = image_aperture(adc, poses, radar, aperture_config(), grid=grid)
    return 10 * np.log10((im.magnitude.astype(np.float64) ** 2).mean(1) + 1e-30), el


def band_rows(p_db, r, el, height: float) -> list[dict]:
    """Per range band: mean power [dB] at the floor's image and over the rest of the band."""
    fe = floor_image_deg(r, height)
    rows = []
    for lo, hi in zip(BANDS[:-1], BANDS[1:]):
        m = (r >= lo) & (r < hi)
        at = np.abs(el[None, :] - fe[m, None]) <= WINDOW_DEG        # [n, Ne]; False where fe is NaN
        p = 10 ** (p_db[m] / 10)
        mean = lambda sel: round(float(10 * np.log10(p[sel].mean())), 1) if sel.any() else None  # noqa: E731
        seen = fe[m][np.isfinite(fe[m])]
        rows.append({"band": f"{lo:g}-{hi:g}", "floor_el_deg": round(float(np.median(seen)), 1) if len(seen) else None,
                     "at_floor_db": mean(at), "rest_db": mean(~at)})
    return rows


def figure(path, maps: dict, r, el, height: float):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(maps), figsize=(4.2 * len(maps), 3.8), sharey=True)
    top = max(float(v.max()) for v in maps.values())
    for ax, (name, p) in zip(np.atleast_1d(axes), maps.items()):
        m = ax.pcolormesh(r, el, p.T, vmin=top - 60, vmax=top, cmap="viridis", shading="auto")
        fe = floor_image_deg(r, height)
        fe[1:][np.abs(np.diff(fe)) > 10] = np.nan               # no line across the jump to the alias
        ax.plot(r, fe, "w--", lw=1, label=f"floor {height:g} m below (its image)")
        ax.set(title=name, xlabel="range [m]")
        ax.legend(loc="lower right", fontsize=7)
    np.atleast_1d(axes)[0].set_ylabel("elevation [deg] (unambiguous -30..30)")
    fig.colorbar(m, ax=axes, label="image power [dB]")
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--stop", type=int, default=2, choices=(1, 2, 3), help="horizontal stop (2: the centre)")
    ap.add_argument("--variants", default="base")
    ap.add_argument("--rays", type=int, default=20_000)
    ap.add_argument("--height", type=float, default=None, help="radar above the floor [m] (default the office's)")
    ap.add_argument("--figure", default=None)
    args = ap.parse_args()
    from millipcd.capture import Capture
    from scenes.grid_office import RADAR_IN_ROOM

    t0 = time.time()
    print("machine:", json.dumps(machine()))
    height = args.height if args.height is not None else RADAR_IN_ROOM[2]
    with tempfile.TemporaryDirectory(prefix="grid-elevation-") as tmp:
        with Capture(real_grid_capture(tmp)) as c:
            radar, poses = c.radar, np.asarray(c.world_T_radar)
            y = np.round(poses[:, 1, 3], 4)
            stops = np.unique(y)[::-1]                 # stop 1 is the left-most (+y)
            idx = np.flatnonzero(y == stops[args.stop - 1])
            real = np.asarray(c.adc[idx.tolist()])
    poses = poses[idx]
    r = np.arange(0.5, 4.0, float(radar.range_resolution))
    maps, rows = {}, {}
    maps["real"], el = image_db(real, poses, radar, r)
    for v in args.variants.split(","):
        maps[v], _ = image_db(simulate(radar, poses, v, args.rays, 16), poses, radar, r)
    for k, p in maps.items():
        rows[k] = band_rows(p, r, el, height)
    print(f"\n{len(idx)} vertical positions of stop {args.stop}; floor {height:g} m below the radar; mean image "
          f"power [dB] at the floor's image (within {WINDOW_DEG:g} deg) / over the rest of each band")
    print(f"{'band [m]':>9s} {'floor el':>9s} " + " ".join(f"{k + ' floor':>16s} {k + ' rest':>14s}" for k in rows))
    for i, b in enumerate(rows["real"]):
        cells = " ".join(f"{str(rows[k][i]['at_floor_db']):>16s} {str(rows[k][i]['rest_db']):>14s}" for k in rows)
        print(f"{b['band']:>9s} {str(b['floor_el_deg']):>9s} {cells}")
    if args.figure:
        figure(args.figure, maps, r, el, height)
        print(f"{args.figure}: range-elevation maps")
    print(json.dumps({"stop": args.stop, "positions": int(len(idx)), "height_m": height, "bands": rows,
                      "wall_s": round(time.time() - t0, 1)}))


if __name__ == "__main__":
    main()
