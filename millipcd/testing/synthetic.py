"""Analytic FMCW returns of ideal point reflectors (numpy only): known answers for tests and benchmarks.

For a reflector at p, TX slot i and RX j at world positions tx, rx, the round-trip delay is
tau = (|p - tx| + |p - rx|) / c and the de-chirped IF sample n of a chirp is (TI sign convention)

    a(p) * exp(j 2 pi (f_s0 tau + S tau n / fs - S tau^2 / 2)),    f_s0 = f0 + S t_adc_start,

summed over reflectors, with a(p) = amplitude / (|p - tx| |p - rx|) (spherical spreading both ways).
The radar is static within a frame (a handheld moves millimetres per frame).
"""

from __future__ import annotations

import numpy as np

from millipcd.radar import C, RadarConfig


def point_target_adc(radar: RadarConfig, targets, world_T_radar, amplitudes=None, noise_std: float = 0.0,
                     seed: int = 0, spreading: bool = True, pattern_exponent: float = 0.0,
                     chunk: int = 16, velocities=None) -> np.ndarray:
    """IF samples of point reflectors seen from a sequence of poses.

    Args:
        targets: float [K, 3] reflector positions in the world frame [m] (at each frame's start).
        world_T_radar: float [F, 4, 4] (or [4, 4]) radar poses.
        amplitudes: float or complex [K] reflector amplitudes (default 1).
        noise_std: std of complex white Gaussian noise per sample (E|n|^2 = noise_std^2).
        spreading: divide by |p - tx| |p - rx| (1/R^2 of the radar equation, in amplitude).
        pattern_exponent: q of a cos(angle off boresight)^q amplitude pattern of each antenna, applied
            twice (TX and RX); 0 is isotropic. Zero gain behind the radar for q > 0.
        velocities: float [K, 3] reflector velocities in the world frame [m/s] (default static): each chirp
            sees the reflectors where they are at its start (``radar.chirp_start_times``), which gives the
            loop-to-loop phase of Doppler; the motion during one chirp's samples is neglected.
    Returns:
        complex64 [F, loop, tx, rx, sample].
    """
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    poses = np.asarray(world_T_radar, dtype=np.float64).reshape(-1, 4, 4)
    amps = np.ones(len(targets)) if amplitudes is None else np.broadcast_to(np.asarray(amplitudes), (len(targets),))
    out = np.empty((len(poses),) + radar.frame_shape, dtype=np.complex64)
    rng = np.random.default_rng(seed)
    for a in range(0, len(poses), chunk):
        T = poses[a:a + chunk]
        if velocities is None:
            sig = _chirps(radar, targets, T, amps, spreading, pattern_exponent)[:, None]   # same for every loop
        else:
            v = np.asarray(velocities, dtype=np.float64).reshape(-1, 3)
            t_chirp = radar.chirp_start_times()
            sig = np.empty((len(T),) + radar.frame_shape, dtype=np.complex128)
            for loop in range(radar.num_loops):
                for slot in range(radar.num_tx):
                    moved = targets + v * t_chirp[loop, slot]
                    sig[:, loop, slot] = _chirps(radar, moved, T, amps, spreading, pattern_exponent)[:, slot]
        frames = np.broadcast_to(sig, (len(T),) + radar.frame_shape).astype(np.complex64)
        if noise_std > 0:
            noise = rng.standard_normal(frames.shape + (2,)).astype(np.float32) * (noise_std / np.sqrt(2))
            frames = frames + (noise[..., 0] + 1j * noise[..., 1])
        out[a:a + len(T)] = frames
    return out


def _chirps(radar: RadarConfig, targets, T, amps, spreading: bool, pattern_exponent: float) -> np.ndarray:
    """complex128 [F, tx, rx, sample]: one chirp per TX slot of reflectors ``targets [K, 3]`` from poses ``T``."""
    n = np.arange(radar.num_samples)
    f_s0 = radar.sampling_start_frequency
    tx_local = radar.tx_positions[list(radar.tx_order)]
    R, t = T[:, :3, :3], T[:, :3, 3]
    tx = np.einsum("fij,tj->fti", R, tx_local) + t[:, None]                  # [F, T, 3]
    rx = np.einsum("fij,rj->fri", R, radar.rx_positions) + t[:, None]         # [F, R, 3]
    d_tx = np.linalg.norm(targets[None, None] - tx[:, :, None], axis=-1)     # [F, T, K]
    d_rx = np.linalg.norm(targets[None, None] - rx[:, :, None], axis=-1)     # [F, R, K]
    tau = (d_tx[:, :, None] + d_rx[:, None]) / C                              # [F, T, R, K]
    amp = amps / (d_tx[:, :, None] * d_rx[:, None]) if spreading else np.broadcast_to(amps, tau.shape)
    if pattern_exponent:
        u = targets[None] - t[:, None]                                        # [F, K, 3]
        cos_off = np.einsum("fki,fi->fk", u, R[:, :, 0]) / np.linalg.norm(u, axis=-1)
        amp = amp * (np.clip(cos_off, 0, 1) ** (2 * pattern_exponent))[:, None, None, :]
    phase0 = 2 * np.pi * (f_s0 * tau - radar.slope * tau ** 2 / 2)
    beat = radar.slope * tau / radar.sample_rate                              # cycles per sample
    return np.einsum("ftrk,ftrkn->ftrn", amp * np.exp(1j * phase0), np.exp(1j * 2 * np.pi * beat[..., None] * n))


def look_at(position, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """world_T_radar [4, 4] of a radar at ``position`` whose boresight (+x) points at ``target``."""
    position, target = np.asarray(position, float), np.asarray(target, float)
    x = target - position
    x /= np.linalg.norm(x)
    y = np.cross(np.asarray(up, float), x)
    if np.linalg.norm(y) < 1e-9:
        y = np.cross([0.0, 1.0, 0.0], x)
    y /= np.linalg.norm(y)
    z = np.cross(x, y)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = position
    return T


def box_room_reflectors(size=(5.0, 4.0, 3.0), spacing: float = 0.15, seed: int = 0) -> np.ndarray:
    """float [K, 3]: reflectors scattered on the walls, floor and ceiling of a box room [0, size]."""
    rng = np.random.default_rng(seed)
    L, W, H = size
    pts = []
    for axis, extent in ((0, L), (1, W), (2, H)):
        others = [i for i in range(3) if i != axis]
        area = size[others[0]] * size[others[1]]
        k = int(area / spacing ** 2)
        for value in (0.0, extent):
            p = np.empty((k, 3))
            p[:, axis] = value
            p[:, others[0]] = rng.uniform(0, size[others[0]], k)
            p[:, others[1]] = rng.uniform(0, size[others[1]], k)
            pts.append(p)
    return np.concatenate(pts)


def write_point_target_capture(path, radar: RadarConfig, targets, world_T_radar, t=None, amplitudes=None,
                               noise_std: float = 0.0, seed: int = 0, ground_truth=None, progress=False,
                               pattern_exponent: float = 0.0, velocities=None):
    """Write a Capture of analytic point reflectors (source "synthetic"; ``velocities`` as in
    :func:`point_target_adc`, the reflectors back at ``targets`` each frame). Returns the path."""
    from tqdm.auto import tqdm

    from millipcd.capture import CaptureWriter

    poses = np.asarray(world_T_radar, dtype=np.float64).reshape(-1, 4, 4)
    t = np.arange(len(poses)) * radar.frame_period if t is None else np.asarray(t, float)
    prov = {"generator": "millipcd.testing.synthetic.point_target_adc", "seed": seed, "num_targets": int(len(targets)),
            "noise_std": noise_std}
    with CaptureWriter(path, radar=radar, source="synthetic", provenance=prov, overwrite=True) as w:
        chunk = 16
        for a in tqdm(range(0, len(poses), chunk), disable=not progress, desc="synthesising", unit="chunk"):
            adc = point_target_adc(radar, targets, poses[a:a + chunk], amplitudes, noise_std, seed + a,
                                   pattern_exponent=pattern_exponent, velocities=velocities)
            for k in range(len(adc)):
                w.append(adc[k], t[a + k], poses[a + k])
        w.set_ground_truth(np.asarray(targets if ground_truth is None else ground_truth, np.float32))
    return path
