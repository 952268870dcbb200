"""Real IWR6843ISK recordings against simulated frames of the same radar configuration.

For each real recording in ../shared/testdata/real_captures (``iwr6843isk_dca1000_mmwave_eyes``: one frame,
85 loops x 3 TX x 4 RX x 512 samples, the corrupt last 3 samples dropped as ``hw import`` does;
``iwr6843isk_sar_grid_zhuoming34``: 192 positions of 32 loops x 2 TX x 4 RX x 256 samples, the median over
positions) it prints the statistics of ``millipcd.imaging.adcstats`` for the real frames and for simulated
frames (``sim.fmcw.Synthesizer`` with the default receiver, ``sim.receiver.Receiver``; and, for reference,
with the receiver off), a table real | sim | diff | within target, and ends with one JSON line.

The simulated scene: point targets on boresight at the ranges of the real recording's own range peaks
(local maxima of its coherent, channel-averaged profile more than 12 dB over the median, beyond the
leakage's bins), each with the real peak's level. A ray-traced room would give other ranges and levels,
so its peak/median figures would test the room, not the receiver; with the targets copied, the figures
that remain free are what the receiver adds (leakage, floor, DC, image) and what it does to the peaks.
The real levels are after the receiver's IF high-pass filter: each target's amplitude is divided by
H(f_beat) (``sim.receiver.hpf_response``) when the simulated receiver has the filter on, so that it comes
out of the filter at the real level (and with the phase drawn for it).
The thermal noise is ``sim.receiver.noise_rms_for`` of the recording's sample rate.
The I/Q image is a property of each board (the two boards differ by 6.8 dB), so it is printed twice: with the
default receiver (one board's calibration), and as ``image_db_board`` with the receiver calibrated on the
recording's own blind estimate (``Receiver.with_image_db``, what a user does for their board), which checks
that the estimate reads back what the model puts in next to the scene, leakage, floor and DC.
Target: every statistic within 3 dB (dB figures) or 25 % (counts, metres, number of peaks) of the real one.

Scene section (``scene``): the grid recording against its ray-traced office, ``scenes.builtin("grid_scan_office")``
simulated at the recording's poses as ``millipcd hw grid-scan`` does (``millipcd.workflows.real_grid.simulate_grid``:
one trace per 16 positions, 2e4 rays, the default receiver; ``--positions N``: every (192 / N)-th position,
one trace per 16 / (192 / N) of them, so the traces stay 12). Both sides, the same positions:
(a) static floor and per-chirp peak/median (``adcstats``, median over frames), within 3 dB;
(b) the per-chirp peak level of the chair (1.60-1.88 m) and of the TV and wall behind it (3.04-3.32 m)
(``grid_profiles.WINDOWS``: median over chirps and channels of the window's largest bin) within 3 dB, and
those peaks over the chirp's median bin within 6 dB;
(c) the frame-mode coarse clouds (``millipcd.imaging.image_frames``, the network's input): points per
position, the share of the points in the depth image's view (``real_grid.crop``) lying more than 0.2 m from
its surfaces (the depth image as points, zero camera offset), and the 10/50/90 % quantiles of the points'
SNR, within 25 %.

    .venv/bin/python benchmarks/real_vs_sim.py [--frames 4] [--positions 48] [--skip-scene]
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

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "testdata" / "real_captures"
DB_STATS = ("noise_floor_dbfs", "static_floor_dbfs", "peak_median_chirp_db", "peak_median_coherent_db",
            "leakage_dbfs", "image_db", "image_db_board")
REL_STATS = ("leakage_m", "dc_counts", "peaks_over_12db")


def eyes():
    """(radar, frames complex [F, L, T, R, N]) of the mmwave_eyes frame, corrupt tail dropped."""
    from hardware.dca1000 import AdcRecording
    from hardware.importer import corrupt_tail
    from hardware.ticfg import read_mmwave_json

    d = REAL / "iwr6843isk_dca1000_mmwave_eyes"
    setup = read_mmwave_json(d / "mmwaveDevice.mmwave.json")
    x = AdcRecording(d / "adc_data.bin", setup.radar, setup.adc_format, quiet=True).read()
    k = corrupt_tail(x)
    radar = setup.radar.replace(num_samples=setup.radar.num_samples - k)
    return radar, x[..., : radar.num_samples], k


def grid():
    from hardware.grid import GRID_DEFAULTS, grid_files, read_position
    from hardware.ticfg import load_setup

    setup = load_setup(GRID_DEFAULTS["config"])
    files = grid_files(REAL / "iwr6843isk_sar_grid_zhuoming34" / "sardata").reshape(-1)
    x = np.stack([read_position(f, setup.radar, setup.adc_format)[0] for f in files])
    return setup.radar, x, 0


def stats_of(frames, radar) -> dict:
    from millipcd.imaging import adcstats

    per = [adcstats.all_stats(f, range_bin=radar.range_bin) for f in frames]
    return {k: float(np.median([p[k] for p in per])) for k in per[0]}


def scene_from(frames, radar, threshold_db=12.0, first_bin=4):
    """(ranges [m], amplitudes [counts]) of the real profile's peaks (median profile over frames)."""
    from millipcd.imaging import adcstats

    p = np.median(np.stack([adcstats.coherent_profile(f).mean(axis=(0, 1)) for f in frames]), axis=0)
    k = adcstats.peak_bins(p, threshold_db, first_bin)
    return k * radar.range_bin, np.sqrt(p[k]) * adcstats.FULL_SCALE


def simulate_frames(radar, ranges, amps_counts, n_frames, receiver=None):
    import torch

    from sim.fmcw import FrontEnd, ReturnPaths, Synthesizer
    from sim.receiver import Receiver, hpf_response, noise_rms_for

    fe = FrontEnd(adc_noise_rms=noise_rms_for(radar.sample_rate), receiver=receiver or Receiver())
    syn = Synthesizer(radar, fe)
    g0 = 10 ** (fe.antenna_gain_dbi / 10)
    a = amps_counts / (g0 * syn.amp_scale * syn.counts_per_unit)      # boresight: TX and RX gain g0 each
    if fe.receiver.hpf:     # the real peaks are post-filter: put in what the filter turns into them
        a = a / np.conj(hpf_response(radar.beat_frequency(ranges), radar))     # the IF carries conj(a)
    rng = np.random.default_rng(0)
    a = a * np.exp(2j * np.pi * rng.random(len(a)))                  # random target phases
    pts = np.stack([ranges, np.zeros_like(ranges), np.zeros_like(ranges)], axis=1)
    paths = ReturnPaths.point_scatterers(pts, a, origin=(0, 0, 0))
    out = []
    for f in range(n_frames):
        g = torch.Generator().manual_seed(1000 + f)
        out.append(syn.frame(paths, np.eye(4), generator=g))
    return np.stack(out)


def within(key, real, sim):
    if key in DB_STATS:
        return abs(sim - real) <= 3.0
    return abs(sim - real) <= 0.25 * abs(real)


# ---- scene section: the grid recording against its simulated office ------------------------------------
SCENE_DB = ("static_floor_dbfs", "peak_median_chirp_db", "chair_dbfs", "tv_dbfs")     # within 3 dB
SCENE_OVER = ("chair_over_median_db", "tv_over_median_db")                            # within 6 dB
SCENE_REL = ("points_per_position", "share_far_from_depth", "snr_p10_db", "snr_p50_db", "snr_p90_db")  # 25 %
SCENE_STATS = SCENE_DB + SCENE_OVER + SCENE_REL


def grid_subset(positions: int, total: int = 192) -> tuple[np.ndarray, int]:
    """(indices int [N] of every (total / N)-th position, keyframe_every keeping one trace per 16 positions)."""
    stride = max(1, total // max(1, positions))
    return np.arange(0, total, stride)[:positions], max(1, 16 // stride)


def real_grid_capture(out_dir) -> Path:
    """The grid recording imported (``hw import-grid``) into ``out_dir``/scan.capture.h5."""
    from hardware.grid import import_grid

    path = Path(out_dir) / "scan.capture.h5"
    import_grid(REAL / "iwr6843isk_sar_grid_zhuoming34" / "sardata", path, overwrite=True, log=lambda *a, **k: None)
    return path


def depth_cloud() -> np.ndarray:
    """float64 [M, 3] the depth image's surfaces as points in the radar frame (zero camera offset), cropped."""
    from millipcd.workflows.real_grid import crop, default_recording, depth_points, voxel_downsample

    raw, _ = depth_points(default_recording())
    return voxel_downsample(crop(raw))


def scene_stats(adc, poses, radar, depth) -> dict:
    """The scene statistics (module docstring) of grid frames ``adc`` complex [F, L, T, R, N] at ``poses``
    float64 [F, 4, 4] (the capture's world frame), against ``depth`` float [M, 3] [m]."""
    from scipy.spatial import cKDTree

    from grid_profiles import WINDOWS
    from millipcd.imaging import adcstats
    from millipcd.imaging.pipeline import image_frames
    from millipcd.workflows.real_grid import crop

    x = np.asarray(adc)
    per = [adcstats.all_stats(f) for f in x]
    out = {k: float(np.median([p[k] for p in per])) for k in ("static_floor_dbfs", "peak_median_chirp_db")}
    power = (np.abs(adcstats.range_spectrum(x)) ** 2).reshape(-1, x.shape[-1])
    median_db = 10 * np.log10(np.maximum(np.median(power, -1), 1e-30))
    rb = float(radar.range_bin)
    for name, key in zip(WINDOWS, ("chair", "tv")):
        lo, hi = WINDOWS[name]
        k = np.arange(int(np.ceil(lo / rb)), int(np.floor(hi / rb)) + 1)
        peak_db = 10 * np.log10(np.maximum(power[:, k].max(-1), 1e-30))
        out[f"{key}_dbfs"] = float(np.median(peak_db))
        out[f"{key}_over_median_db"] = float(np.median(peak_db - median_db))
    cloud = image_frames(x, poses, radar, mode="frame", progress=False)
    out["points_per_position"] = len(cloud) / len(x)
    seen = crop(cloud.xyz)
    d = cKDTree(depth).query(seen)[0] if len(seen) else np.zeros(0)
    out["share_far_from_depth"] = float(np.mean(d > 0.2)) if len(d) else float("nan")
    snr = np.asarray(cloud.attributes["snr_db"], np.float64)
    for q in (10, 50, 90):
        out[f"snr_p{q}_db"] = float(np.percentile(snr, q)) if len(snr) else float("nan")
    return out


def simulate_office(radar, poses, work_dir, room=None, rays: int = 20_000, keyframe_every: int = 16,
                    seed: int = 0) -> np.ndarray:
    """complex [F, L, T, R, N]: ``room`` (default ``scenes.builtin("grid_scan_office")``) simulated at the
    grid ``poses`` [F, 4, 4] as ``millipcd hw grid-scan`` does (its room saved to ``work_dir``/room first)."""
    import scenes
    from millipcd.capture import Capture
    from millipcd.workflows.real_grid import simulate_grid
    from scenes.grid_office import room_T_radar

    room = room if room is not None else scenes.builtin("grid_scan_office")
    room_dir = room.save(Path(work_dir) / "room", preview=False)
    sim_path = Path(work_dir) / "sim.capture.h5"
    simulate_grid(room_dir, sim_path, radar, poses, room_T_radar(), seed=seed, rays=rays,
                  keyframe_every=keyframe_every)
    with Capture(sim_path) as c:
        return np.asarray(c.adc[:])


def scene_within(key, real, sim) -> bool:
    if key in SCENE_DB:
        return abs(sim - real) <= 3.0
    if key in SCENE_OVER:
        return abs(sim - real) <= 6.0
    return abs(sim - real) <= 0.25 * abs(real)


def scene_rows(real: dict, sim: dict) -> dict:
    """{statistic: {real, sim, diff, met}} of two ``scene_stats`` dicts."""
    return {k: {"real": round(real[k], 3), "sim": round(sim[k], 3), "diff": round(sim[k] - real[k], 3),
                "met": bool(scene_within(k, real[k], sim[k]))} for k in SCENE_STATS}


def print_scene_table(rows: dict) -> None:
    print(f"{'statistic':24s} {'real':>9s} {'sim':>9s} {'diff':>8s} {'met':>5s}  target")
    for k, r in rows.items():
        target = "3 dB" if k in SCENE_DB else "6 dB" if k in SCENE_OVER else "25 %"
        print(f"{k:24s} {r['real']:9.3f} {r['sim']:9.3f} {r['diff']:+8.3f} {'yes' if r['met'] else 'NO':>5s}  {target}")


def scene_section(positions: int = 192, rays: int = 20_000, room=None) -> dict:
    """The grid recording against its simulated office at ``positions`` of its 192 poses (see the module)."""
    import tempfile

    from millipcd.capture import Capture

    idx, every = grid_subset(positions)
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix="real-vs-sim-") as tmp:
        with Capture(real_grid_capture(tmp)) as c:
            radar, poses, real_adc = c.radar, np.asarray(c.world_T_radar)[idx], np.asarray(c.adc[idx.tolist()])
        depth = depth_cloud()
        real = scene_stats(real_adc, poses, radar, depth)
        t1 = time.time()
        sim = scene_stats(simulate_office(radar, poses, tmp, room, rays, every), poses, radar, depth)
    rows = scene_rows(real, sim)
    print(f"\nscene: grid recording against scenes.builtin('grid_scan_office'), {len(idx)} of 192 positions, "
          f"{rays} rays, one trace per {every} positions")
    print_scene_table(rows)
    return {"positions": int(len(idx)), "rays": rays, "keyframe_every": every, "stats": rows,
            "met": sum(r["met"] for r in rows.values()), "of": len(rows),
            "sim_wall_s": round(time.time() - t1, 1), "wall_s": round(time.time() - t0, 1)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=4, help="simulated frames per recording (median of their stats)")
    ap.add_argument("--positions", type=int, default=192, help="grid positions of the scene section (of 192)")
    ap.add_argument("--rays", type=int, default=20_000, help="rays per trace of the scene section")
    ap.add_argument("--skip-scene", action="store_true", help="only the receiver statistics (point targets)")
    args = ap.parse_args()
    from sim.receiver import Receiver

    t0 = time.time()
    print("machine:", json.dumps(machine()))
    results = {}
    for name, load in (("mmwave_eyes", eyes), ("sar_grid", grid)):
        radar, real, trimmed = load()
        ranges, amps = scene_from(real, radar)
        r = stats_of(real, radar)
        s = stats_of(simulate_frames(radar, ranges, amps, args.frames), radar)
        o = stats_of(simulate_frames(radar, ranges, amps, args.frames, Receiver.off()), radar)
        board = Receiver().with_image_db(r["image_db"])
        r["image_db_board"] = r["image_db"]
        s["image_db_board"] = stats_of(simulate_frames(radar, ranges, amps, args.frames, board), radar)["image_db"]
        o["image_db_board"] = o["image_db"]
        L, T, R, N = radar.frame_shape
        print(f"\n{name}: {len(real)} real frame(s) of {L} loops x {T} TX x {R} RX x {N} samples at "
              f"{radar.sample_rate / 1e6:.3f} Msps (corrupt tail samples dropped: {trimmed}); scene: "
              f"{len(ranges)} point targets at {', '.join(f'{x:.2f}' for x in ranges[:8])}"
              f"{' ...' if len(ranges) > 8 else ''} m")
        print(f"{'statistic':26s} {'real':>9s} {'sim':>9s} {'diff':>8s} {'within':>7s} {'sim, rx off':>12s}")
        rows = {}
        for k in DB_STATS + REL_STATS:
            if k not in r:
                continue
            ok = within(k, r[k], s[k])
            rows[k] = {"real": round(r[k], 3), "sim": round(s[k], 3), "diff": round(s[k] - r[k], 3),
                       "within": bool(ok), "sim_receiver_off": round(o[k], 3)}
            print(f"{k:26s} {r[k]:9.2f} {s[k]:9.2f} {s[k] - r[k]:+8.2f} {'yes' if ok else 'NO':>7s} {o[k]:12.2f}")
        default = {k: v for k, v in rows.items() if k != "image_db_board"}
        results[name] = {"frames_real": len(real), "frames_sim": args.frames, "targets": len(ranges),
                         "trimmed_samples": trimmed, "stats": rows,
                         "within": sum(v["within"] for v in default.values()), "of": len(default),
                         "board_iq": {"iq_gain": board.iq_gain, "iq_phase_deg": board.iq_phase_deg}}
    if not args.skip_scene:
        results["scene"] = scene_section(args.positions, args.rays)
    results["wall_s"] = round(time.time() - t0, 1)
    results["receiver"] = Receiver().__dict__
    print(json.dumps(results))


if __name__ == "__main__":
    main()
