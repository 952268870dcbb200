"""Analytic handheld motion and the radar returns it gives, shared by the hardware tests."""

import numpy as np
from scipy.spatial.transform import Rotation

from hardware.poses import make_pose


def trajectory(t):
    """Analytic handheld motion: a 1 m circle with bobbing, yaw following the path plus pitch/roll sway.
    Returns world_T_phone float64 [T, 4, 4]."""
    t = np.asarray(t, float)
    p = np.stack([np.cos(0.5 * t), np.sin(0.5 * t), 1.4 + 0.05 * np.sin(1.3 * t)], axis=-1)
    euler = np.stack([0.1 * np.sin(0.9 * t), 0.2 * np.sin(0.7 * t), 0.5 * t + np.pi / 2], axis=-1)
    return make_pose(Rotation.from_euler("xyz", euler).as_matrix(), p)


# moving segments [start, end] s of the phone clock (irregular, so only one alignment fits)
SEGMENTS = [(1.0, 1.8), (2.6, 2.9), (4.0, 5.5), (6.1, 6.4), (7.5, 8.7), (9.2, 9.5)]


def position(t):
    """x position [m]: 0.25 m/s during each segment (smooth ramps), still in between."""
    t = np.asarray(t, float)
    x = np.zeros_like(t)
    for a, b in SEGMENTS:
        s = np.clip((t - a) / (b - a), 0, 1)
        x += 0.25 * (b - a) * (3 * s ** 2 - 2 * s ** 3)  # smoothstep: C1 and still at both ends
    return np.stack([x, np.zeros_like(t), np.full_like(t, 1.2)], axis=-1)


def simulate(t_phone_of_frame, radar, targets, rng):
    """complex64 [F, loop, tx, rx, sample]: point targets seen from the moving radar (+ noise)."""
    p = position(t_phone_of_frame)
    n = np.arange(radar.num_samples)
    adc = np.zeros((len(p),) + radar.frame_shape, np.complex64)
    for tgt in targets:
        R = np.linalg.norm(tgt - p, axis=1)[:, None]
        sig = np.exp(1j * (2 * np.pi * radar.beat_frequency(R) * n / radar.sample_rate + 4 * np.pi * R / radar.wavelength))
        adc += sig[:, None, None, None, :].astype(np.complex64)
    return adc + 0.01 * (rng.standard_normal(adc.shape) + 1j * rng.standard_normal(adc.shape)).astype(np.complex64)
