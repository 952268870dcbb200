"""Estimate the phone-to-radar clock offset from the recordings themselves.

A handheld scan alternates moving and pausing. The radar sees motion as change of its complex range
profile from one frame to the next (a displacement of a quarter wavelength, ~1.2 mm, already turns the
phase of every reflector); the phone sees it as speed. The offset that best lines up the two signals
(normalised cross-correlation over the overlap) is the clock offset: radar time = phone time + offset.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import RotationSpline, Rotation

from hardware.poses import PoseTrack
from millipcd.rangefft import range_spectrum


def radar_motion(frames) -> np.ndarray:
    """float [F]: relative change of the complex range profile of each frame's first chirp from the
    previous frame's (0 = static scene; ~1.4 = unrelated profiles). ``frames``: iterable of complex
    [loop, tx, rx, sample] (an AdcRecording works and is read one frame at a time)."""
    prev, out = None, []
    for adc in frames:
        x = np.asarray(adc)[0]  # first loop: [tx, rx, sample]
        prof = range_spectrum(x, "hann", remove_dc=True)
        if prev is None:
            out.append(np.nan)
        else:
            out.append(np.linalg.norm(prof - prev) / max(np.linalg.norm(prof) + np.linalg.norm(prev), 1e-12) * 2)
        prev = prof
    m = np.array(out, dtype=np.float64)
    if len(m) > 1:
        m[0] = m[1]
    return m


def phone_motion(track: PoseTrack, t, frame_period: float, wavelength: float = 5e-3, lever: float = 0.3) -> np.ndarray:
    """float [T] in [0, 1): the phone's motion at phone times ``t`` as the radar would see it.

    Speed [m/s] plus angular speed x ``lever`` [m], turned into the displacement per radar frame and
    saturated like ``radar_motion``: it changes little beyond a quarter wavelength per frame.
    """
    v = CubicSpline(track.t, track.world_T_phone[:, :3, 3], axis=0)(t, 1)
    w = RotationSpline(track.t, Rotation.from_matrix(track.world_T_phone[:, :3, :3]))(t, 1)
    speed = np.linalg.norm(v, axis=1) + lever * np.linalg.norm(w, axis=1)
    return 1 - np.exp(-speed * frame_period / (wavelength / 4))


def estimate_clock_offset(t_radar, motion, track: PoseTrack, search: float = 5.0, guess: float | None = None,
                          min_overlap: float = 0.5, wavelength: float = 5e-3) -> tuple[float, float]:
    """(offset [s], correlation) maximising the correlation of radar ``motion`` [F] at ``t_radar`` [F]
    with the phone's motion, over offsets within ``guess +- search`` s (guess: starts aligned).
    Resolution: a tenth of the frame period (parabolic refinement of the best step)."""
    t_radar = np.asarray(t_radar, dtype=np.float64)
    motion = np.asarray(motion, dtype=np.float64)
    dt = float(np.median(np.diff(t_radar)))
    guess = float(t_radar[0] - track.t[0]) if guess is None else guess
    grid = np.arange(track.t[0], track.t[-1], dt / 4)
    phone = phone_motion(track, grid, dt, wavelength)
    offsets = guess + np.arange(-search, search + dt / 2, dt / 2)
    scores = np.full(len(offsets), -np.inf)
    for k, off in enumerate(offsets):
        tp = t_radar - off
        inside = (tp >= grid[0]) & (tp <= grid[-1])
        if inside.sum() < max(8, min_overlap * len(t_radar)):
            continue
        a = motion[inside] - motion[inside].mean()
        b = np.interp(tp[inside], grid, phone)
        b = b - b.mean()
        den = np.linalg.norm(a) * np.linalg.norm(b)
        if den > 0:
            scores[k] = float(a @ b / den)
    k = int(np.argmax(scores))
    if not np.isfinite(scores[k]):
        raise ValueError("clock offset: the pose and radar time ranges overlap too little to estimate it; "
                         "pass the offset")
    best = offsets[k]
    if 0 < k < len(offsets) - 1 and np.isfinite(scores[k - 1]) and np.isfinite(scores[k + 1]):
        y0, y1, y2 = scores[k - 1], scores[k], scores[k + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            best += 0.5 * (y0 - y2) / den * (dt / 2)
    return float(best), float(scores[k])
