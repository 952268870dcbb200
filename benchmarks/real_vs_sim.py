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
The thermal noise is ``sim.receiver.noise_rms_for`` of the recording's sample rate.
The I/Q image is a property of each board (the two boards differ by 6.8 dB), so it is printed twice: with the
default receiver (one board's calibration), and as ``image_db_board`` with the receiver calibrated on the
recording's own blind estimate (``Receiver.with_image_db``, what a user does for their board), which checks
that the estimate reads back what the model puts in next to the scene, leakage, floor and DC.
Target: every statistic within 3 dB (dB figures) or 25 % (counts, metres, number of peaks) of the real one.

    .venv/bin/python benchmarks/real_vs_sim.py [--frames 4]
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
    from sim.receiver import Receiver, noise_rms_for

    fe = FrontEnd(adc_noise_rms=noise_rms_for(radar.sample_rate), receiver=receiver or Receiver())
    syn = Synthesizer(radar, fe)
    g0 = 10 ** (fe.antenna_gain_dbi / 10)
    a = amps_counts / (g0 * syn.amp_scale * syn.counts_per_unit)      # boresight: TX and RX gain g0 each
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=4, help="simulated frames per recording (median of their stats)")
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
    results["wall_s"] = round(time.time() - t0, 1)
    results["receiver"] = Receiver().__dict__
    print(json.dumps(results))


if __name__ == "__main__":
    main()
