"""A real recording -> Capture: DCA1000 ADC + radar config (+ phone poses, + phone point cloud).

Frame times: a DCA1000 file carries no timestamps, so frame i starts at ``t0 + i * frame_period`` on the
radar clock (the hardware-triggered frame timer is far more regular than any host clock).

Corrupt last samples: some recordings end every chirp with a few garbage samples (the shared
``iwr6843isk_dca1000_mmwave_eyes`` frame: samples 509-511 of 512 have a median magnitude of 1.8e3-1.2e4
counts against ~40-120 for the rest, in every chirp and channel; they put a broadband step into every
range profile and raise the frame's mean by ~30 counts). ``corrupt_tail`` finds them (the trailing sample
indices whose median magnitude over all chirps and channels is more than ``CORRUPT_FACTOR`` times the
median of the rest) and the importer drops them: the capture holds ``num_samples - k`` samples per chirp and
its radar config says so (``num_samples`` reduced; the start frequency, slope and sample rate are unchanged,
so the range axis c fs / (2 S N) follows the new N). The report and provenance record ``trimmed_samples`` (an
int; the provenance adds ``trimmed_by``); ``trim_tail=0`` keeps every sample, an integer trims exactly that many.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hardware.dca1000 import AdcFormat, AdcRecording
from hardware.ticfg import load_setup
from millipcd.radar import FIELD_OF_VIEW_DEG, in_field_of_view

CORRUPT_FACTOR = 10.0   # a trailing sample index this many times louder (median magnitude) than the rest
MAX_CORRUPT_TAIL = 16   # at most this many trailing samples are considered


def corrupt_tail(frames: np.ndarray, factor: float = CORRUPT_FACTOR, max_tail: int = MAX_CORRUPT_TAIL) -> int:
    """How many trailing samples of every chirp are corrupt in ``frames`` (complex [..., sample]): the
    longest run at the end whose median magnitude (over everything but the sample axis) exceeds ``factor``
    times the median magnitude of the other samples. 0 when the tail looks like the rest."""
    x = np.asarray(frames)
    n = x.shape[-1]
    med = np.median(np.abs(x.reshape(-1, n)), axis=0)                  # [sample]
    tail = min(max_tail, n // 4)
    body = np.median(med[: n - tail]) if n - tail > 0 else 0.0
    k = 0
    while k < tail and med[n - 1 - k] > factor * max(body, 1e-12):
        k += 1
    return k


DEFAULT_FOV_DEG = FIELD_OF_VIEW_DEG  # half-angles (azimuth, elevation) of the IWR6843ISK's useful field of view


def visible_points(points, world_T_radar, fov_deg=DEFAULT_FOV_DEG, max_range: float = 10.0,
                   every: int = 5) -> np.ndarray:
    """bool [M]: points (float [M, 3], world [m]) inside the radar's field of view and range
    (:func:`millipcd.radar.in_field_of_view`, the one shared with simulated ground truth) from at least
    one pose (float [F, 4, 4]; every ``every``-th pose is used). No occlusion test."""
    pts = np.asarray(points, dtype=np.float64)
    seen = np.zeros(len(pts), dtype=bool)
    for T in np.asarray(world_T_radar)[::max(1, every)]:
        seen |= in_field_of_view(pts, T, fov_deg, max_range)
    return seen


def downsample(points: np.ndarray, n: int, voxel: float = 0.01, seed: int = 0) -> np.ndarray:
    """At most ``n`` points: one per ``voxel`` [m] cell, then a seeded random subset."""
    pts = np.asarray(points, dtype=np.float32)
    _, first = np.unique(np.floor(pts / voxel).astype(np.int64), axis=0, return_index=True)
    pts = pts[np.sort(first)]
    if len(pts) > n:
        pts = pts[np.sort(np.random.default_rng(seed).choice(len(pts), n, replace=False))]
    return pts


def read_cloud(path) -> np.ndarray:
    """float64 [M, 3] vertices of a PLY (``millipcd.ply.read_ply``) or of any other point cloud / mesh file
    trimesh reads [m]."""
    import trimesh

    from millipcd.ply import read_ply

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such point cloud")
    try:
        if path.suffix.lower() == ".ply":
            v = read_ply(path)[0]
        else:
            v = getattr(trimesh.load(path, process=False), "vertices", np.zeros((0, 3)))
    except Exception as e:  # trimesh raises many kinds for a bad file
        raise ValueError(f"{path}: not a readable point cloud ({e})") from None
    v = np.asarray(v, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0 or not np.all(np.isfinite(v)):
        raise ValueError(f"{path}: no finite [M, 3] points")
    return v


def analytic_signal(chirps: np.ndarray) -> np.ndarray:
    """Real-only ADC samples (complex64 [..., sample] with zero imaginary part, as
    ``hardware.dca1000`` reads layout ``real``) -> complex64 [..., sample]: the analytic signal (FFT
    Hilbert transform over the samples: negative beat frequencies zeroed, positive ones doubled).

    A capture's range axis assumes complex sampling (bins over [0, fs) all positive ranges). Real samples
    have a mirror-symmetric spectrum, so taken as they are every target also appears at the mirrored bin
    (N - k, up to twice the range) with equal power. After this a target at bin k < N/2 stays there alone;
    the unambiguous range is half the complex-sampling one, c fs / (4 S).
    """
    x = np.asarray(chirps).real
    n = x.shape[-1]
    h = np.zeros(n)
    h[0] = 1.0
    if n % 2 == 0:
        h[n // 2] = 1.0
        h[1:n // 2] = 2.0
    else:
        h[1:(n + 1) // 2] = 2.0
    return np.fft.ifft(np.fft.fft(x, axis=-1) * h, axis=-1).astype(np.complex64)


def _estimate_offset(rec: AdcRecording, t, track, log, min_correlation: float = 0.3) -> tuple[float, str]:
    """Clock offset from motion (hardware.clocksync), or the starts aligned when motion does not tell."""
    from hardware.clocksync import estimate_clock_offset, radar_motion

    start = float(t[0] - track.t[0])
    if rec.num_frames < 50:
        log(f"{rec.path}: {rec.num_frames} frames are too few to estimate the clock offset: starts aligned")
        return start, "start"
    try:
        offset, corr = estimate_clock_offset(t, radar_motion(rec.iter_frames()), track,
                                             wavelength=rec.radar.wavelength)
    except ValueError as e:
        log(f"{rec.path}: {e}: starts aligned")
        return start, "start"
    if corr < min_correlation:
        log(f"{rec.path}: radar and phone motion correlate weakly ({corr:.2f}): clock offset from aligned starts")
        return start, "start"
    log(f"{rec.path}: clock offset {offset:.4f} s estimated from motion (correlation {corr:.2f})")
    return offset, f"motion (correlation {corr:.3f})"


def import_capture(adc, config, output, layout: str | None = None, poses=None, pose_format: str = "auto",
                   extrinsic=None, clock_offset: float | str | None = None, t0: float = 0.0, cloud=None,
                   gt_points: int = 200_000, overwrite: bool = False, trim_tail: int | None = None,
                   log=print) -> dict:
    """Write ``output`` (a *.capture.h5, source "iwr6843") and return a report dict.

    ``trim_tail``: None (default) drops the corrupt last samples of each chirp found by ``corrupt_tail``
    in the first frames; 0 keeps all; k > 0 drops exactly k. The capture's ``num_samples`` says what was kept.

    ``clock_offset`` (radar time = phone time + offset [s]): a number; "start" (first pose at the first
    frame); or None / "auto": estimated from motion (hardware.clocksync), falling back to "start".
    """
    from tqdm import tqdm

    from millipcd import __version__
    from millipcd.capture import CaptureWriter

    if Path(output).exists() and not overwrite:  # before any slow work
        raise FileExistsError(f"{output}: exists (pass --overwrite to replace it)")
    setup = load_setup(config)
    fmt = setup.adc_format if layout is None else AdcFormat(layout, setup.adc_format.rx_interleaved)
    rec = AdcRecording(adc, setup.radar, fmt, quiet=True)
    if rec.dropped_bytes or rec.misaligned_at is not None:
        log(rec.report())
    radar = setup.radar
    t = t0 + np.arange(rec.num_frames) * radar.frame_period
    n_full = radar.num_samples
    if trim_tail is None:
        trim = corrupt_tail(np.stack([rec[i] for i in range(min(rec.num_frames, 4))])) if rec.num_frames else 0
    else:
        trim = int(trim_tail)
        if not 0 <= trim < n_full:
            raise ValueError(f"trim_tail {trim}: expected 0 .. {n_full - 1} (the chirps have {n_full} samples)")
    if trim:
        radar = radar.replace(num_samples=n_full - trim)
    trim_note = (f"{adc}: the last {trim} of {n_full} samples of every chirp "
                 + ("are corrupt" if trim_tail is None else "are dropped as asked")
                 + f": dropped; the capture holds {radar.num_samples} samples per chirp (its radar config says so)"
                 ) if trim else None   # told once the inputs are checked (an error stays one line)
    report = {"output": str(output), "frames_in_adc": rec.num_frames, "dropped_bytes": rec.dropped_bytes,
              "layout": fmt.layout, "trimmed_samples": trim, "num_samples": radar.num_samples}
    real = fmt.layout == "real"
    if real:
        log(f"{adc}: real-only ADC samples: stored as their analytic signal (complex); unambiguous range "
            f"{radar.max_range / 2:.2f} m, half the {radar.max_range:.2f} m of complex sampling")
    frames = np.arange(rec.num_frames)
    if poses is None:
        world_T_radar = np.broadcast_to(np.eye(4), (rec.num_frames, 4, 4))
        log(f"{adc}: no poses given: every frame gets the static identity pose")
        report["poses"] = "static"
    else:
        from hardware.poses import read_poses, synchronise

        track = read_poses(poses, pose_format)
        method = "given"
        if clock_offset in (None, "auto"):
            clock_offset, method = _estimate_offset(rec, t, track, log)
        elif clock_offset == "start":
            clock_offset, method = float(t[0] - track.t[0]), "start"
        sync = synchronise(track, t, phone_T_radar=extrinsic, clock_offset=float(clock_offset))
        report["clock_offset_method"] = method
        if not sync.keep.any():
            raise ValueError(f"{poses}: poses cover phone time {track.t[0]:.3f}..{track.t[-1]:.3f} s, none of the "
                             f"radar frames (radar time {t[0]:.3f}..{t[-1]:.3f} s, clock offset {sync.clock_offset} s)")
        frames, world_T_radar = frames[sync.keep], sync.world_T_radar
        if sync.dropped_before or sync.dropped_after:
            log(f"{poses}: {sync.dropped_before} frames before and {sync.dropped_after} after the poses' time "
                "range dropped")
        report.update(poses=str(poses), clock_offset=sync.clock_offset, dropped_before=sync.dropped_before,
                      dropped_after=sync.dropped_after)
    provenance = {"generator": f"millipcd {__version__} hw import", "adc": str(adc), "config": str(config),
                  "adc_layout": fmt.layout, "dropped_bytes": rec.dropped_bytes,
                  "trimmed_samples": trim, "samples_per_chirp_recorded": n_full,
                  **({"trimmed_by": "hardware.importer.corrupt_tail" if trim_tail is None else "trim_tail"}
                     if trim else {}),
                  **({"real_sampling": "analytic signal (FFT Hilbert transform over the samples); ranges "
                                       "beyond max_range / 2 are not observable"} if real else {}),
                  "poses": None if poses is None else str(poses),
                  "frame_time": "t0 + i * frame_period (radar clock)",
                  **{k: report[k] for k in ("clock_offset", "clock_offset_method", "dropped_before", "dropped_after")
                     if k in report}}
    if extrinsic is not None:
        from hardware.poses import load_extrinsic

        provenance["phone_T_radar"] = load_extrinsic(extrinsic).tolist()
    gt = None
    if cloud is not None:  # before the output is created, so that a bad cloud leaves no half-written file
        pts = read_cloud(cloud)
        seen = visible_points(pts, world_T_radar, max_range=min(radar.max_range, 10.0))
        if not seen.any():
            raise ValueError(f"{cloud}: no point of the cloud is in the radar's field of view along the trajectory")
        gt = downsample(pts[seen], gt_points)
        provenance.update(cloud=str(cloud), ground_truth=f"{int(seen.sum())} of {len(pts)} points visible "
                                                         f"(FoV half-angles {DEFAULT_FOV_DEG} deg), {len(gt)} kept")
        report["ground_truth_points"] = len(gt)
    if trim_note:
        log(trim_note)
    with CaptureWriter(output, radar=radar, source="iwr6843", provenance=provenance, overwrite=overwrite) as w:
        if gt is not None:
            w.set_ground_truth(gt)
        for k, i in enumerate(tqdm(frames, desc="frames", unit="frame", disable=len(frames) < 50, leave=False)):
            frame = rec[int(i)][..., : radar.num_samples]
            w.append(analytic_signal(frame) if real else frame, t[i], world_T_radar[k])
    report["frames"] = int(len(frames))
    log(f"{output}: {len(frames)} frame{'s' if len(frames) != 1 else ''} written")
    return json.loads(json.dumps(report))
