"""Synthetic free-hand scans: a person walks through a room holding the radar (numpy only).

The walk: waypoints drawn in the room's free space (``room.walkable``) joined by a C2 spline, travelled
at a speed that wanders between 0.3 and 1.2 m/s with pauses (speed eased to 0 and back), slower
in tight turns. The hand: the
radar is held ``reach`` ahead of the body at 1.0-1.6 m (``height_range``), its yaw sweeping up to +-40 deg around the walking
direction, pitch up to +-20 deg (clipped to +-40), plus a small tremor. Every component is a smooth
function of time, so positions and orientations have continuous velocity. All randomness comes from one
seed.

Radar frame (docs/ARCHITECTURE.md): +x boresight, +y left, +z up; ``world_T_radar`` maps radar to world coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator
from scipy.ndimage import gaussian_filter1d

from millipcd.options import NO_OPTION, option
from scenes.geometry import points_in_polygon


@dataclass(frozen=True)
class HandheldStyle:
    """How a person scans. Speeds [m/s], heights and lengths [m], angles [deg], times [s]."""

    speed_range: tuple[float, float] = field(default=(0.3, 1.2), metadata=NO_OPTION)
    pause_every: float = field(default=6.0, metadata=NO_OPTION)  # mean time between pauses
    pause_duration: tuple[float, float] = field(default=(0.5, 2.0), metadata=NO_OPTION)
    # the radar's height above the floor; a network trained on one band of heights learns where the floor
    # is from the band, not from the returns, so training data may widen it (a tripod or grid scan sits lower)
    height_range: tuple[float, float] = field(default=(1.0, 1.6), metadata=option(
        "the radar's height above the floor, lowest and highest [m]", metavar="M"))
    reach: float = field(default=0.35, metadata=NO_OPTION)  # hand ahead of the body
    yaw_sweep: float = field(default=40.0, metadata=NO_OPTION)  # max |yaw - walking direction|
    pitch_sweep: float = field(default=20.0, metadata=NO_OPTION)
    max_pitch: float = field(default=40.0, metadata=NO_OPTION)
    sweep_period: tuple[float, float] = field(default=(2.5, 8.0), metadata=NO_OPTION)
    tremor_deg: float = field(default=0.3, metadata=NO_OPTION)
    tremor_m: float = field(default=0.0005, metadata=NO_OPTION)  # hand tremor amplitude [m]
    clearance: float = field(default=0.45, metadata=NO_OPTION)  # body to walls and furniture
    max_lateral_acc: float = field(default=0.5, metadata=NO_OPTION)  # [m/s^2] in turns
    max_turn_rate: float = field(default=1.0, metadata=NO_OPTION)  # [rad/s] of the walking direction

    def __post_init__(self):
        lo_hi = tuple(self.height_range)
        if len(lo_hi) != 2 or not 0.2 < lo_hi[0] + 0.1 < lo_hi[1] - 0.1:
            raise ValueError(f"HandheldStyle: height_range must be (lowest, highest) [m] with 0.1 m < lowest and "
                             f"highest - lowest > 0.2 m, got {self.height_range}")
        object.__setattr__(self, "height_range", (float(lo_hi[0]), float(lo_hi[1])))


@dataclass
class Trajectory:
    """Poses of a scan at the frame rate.

    t: float64 [F] frame start times [s]; world_T_radar: float64 [F, 4, 4] true poses (drive the tracer);
    recorded_T_radar: float64 [F, 4, 4] poses as a phone would record them (== true without an error
    model); velocity: float64 [F, 3] radar velocity in the world [m/s].
    """

    t: np.ndarray
    world_T_radar: np.ndarray
    recorded_T_radar: np.ndarray
    velocity: np.ndarray

    def __len__(self):
        return len(self.t)


def rotation_zyx(yaw, pitch, roll) -> np.ndarray:
    """float64 [..., 3, 3] = Rz(yaw) Ry(-pitch) Rx(roll) [rad]; positive pitch tilts +x (boresight) up."""
    yaw, pitch, roll = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (yaw, pitch, roll)))
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    R = np.empty(yaw.shape + (3, 3))
    # columns: images of the radar axes x (boresight), y (left), z (up)
    R[..., 0, 0], R[..., 1, 0], R[..., 2, 0] = cy * cp, sy * cp, sp
    R[..., 0, 1], R[..., 1, 1], R[..., 2, 1] = -sy * cr - cy * sp * sr, cy * cr - sy * sp * sr, cp * sr
    R[..., 0, 2], R[..., 1, 2], R[..., 2, 2] = sy * sr - cy * sp * cr, -cy * sr - sy * sp * cr, cp * cr
    return R


def _smooth_noise(rng, n, dt, period, scale=1.0):
    """Zero-mean smooth random signal [n] with correlation time ~ ``period`` [s], unit-ish amplitude."""
    pad = int(3 * period / dt) + 1
    x = gaussian_filter1d(rng.standard_normal(n + 2 * pad), sigma=max(period / dt / 2, 1.0))[pad:pad + n]
    return scale * x / (x.std() + 1e-12)


def _sweep(rng, t, amplitude, periods):
    """Sum of two sinusoids with random periods/phases, scaled so |value| <= amplitude."""
    out = np.zeros_like(t)
    for _ in range(2):
        T = rng.uniform(*periods)
        out += np.sin(2 * np.pi * t / T + rng.uniform(0, 2 * np.pi)) * rng.uniform(0.5, 1.0)
    return amplitude * out / 2.0


def _segment_free(room, a, b, clearance, step=0.1) -> bool:
    n = max(2, int(np.linalg.norm(b - a) / step) + 1)
    s = np.linspace(0, 1, n)[:, None]
    return bool(np.all(room.walkable(a + s * (b - a), clearance)))


def _waypoints(room, rng, length_needed, clearance):
    lo, hi = np.asarray(room.bounds)[:, :2]
    cand = rng.uniform(lo, hi, size=(4000, 2))
    free = cand[room.walkable(cand, clearance)]
    if len(free) < 2:
        raise ValueError(f"{getattr(room, 'path', 'room')}: no free floor space with {clearance} m clearance "
                         "for a handheld trajectory")
    pts = [free[rng.integers(len(free))]]
    total, heading = 0.0, rng.uniform(0, 2 * np.pi)
    while total < length_needed:
        for _ in range(60):   # prefer turns of < 90 deg, segments 0.8-3 m, straight lines in free space
            ang = heading + rng.normal(0, 0.9)
            nxt = pts[-1] + rng.uniform(0.8, 3.0) * np.array([np.cos(ang), np.sin(ang)])
            if _segment_free(room, pts[-1], nxt, clearance):
                break
        else:
            nxt = free[rng.integers(len(free))]
            for _ in range(100):   # the same free point again would give the spline a zero-length segment
                if np.linalg.norm(nxt - pts[-1]) > 1e-6:
                    break
                nxt = free[rng.integers(len(free))]
            else:
                raise ValueError(f"{getattr(room, 'path', 'room')}: one free floor point only with {clearance} m "
                                 "clearance: no handheld trajectory")
            ang = np.arctan2(*(nxt - pts[-1])[::-1])
        total += float(np.linalg.norm(nxt - pts[-1]))
        heading = ang
        pts.append(nxt)
    return np.array(pts)


def _rate_limited(angle: np.ndarray, max_step: float) -> np.ndarray:
    """float [F]: ``angle`` [F] [rad] followed with steps of at most ``max_step`` [rad] per sample."""
    out = np.empty_like(angle)
    out[0] = angle[0]
    for k in range(1, len(angle)):
        out[k] = out[k - 1] + np.clip(angle[k] - out[k - 1], -max_step, max_step)
    return out


def _assemble(t, pos, yaw, pitch, roll, dt, pose_error, seed) -> "Trajectory":
    """A Trajectory from times ``t`` [F] [s], positions ``pos`` [F, 3] [m] and Z-Y-X angles [F] [rad]: poses,
    finite-difference velocity, and the recorded poses (with ``pose_error`` applied when given)."""
    n = len(t)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = rotation_zyx(yaw, pitch, roll)
    T[:, :3, 3] = pos
    velocity = np.gradient(pos, dt, axis=0) if n > 1 else np.zeros((n, 3))
    recorded = T if pose_error is None else pose_error.apply(T, t, seed)
    return Trajectory(t=t, world_T_radar=T, recorded_T_radar=recorded, velocity=velocity)


def _walk(spline, chord, speed, style, n, dt):
    """(body [F, 2] [m], heading [F] [rad]) along path ``spline`` of (approximate) arc length parameter ``chord``:
    walking ``speed`` [F] [m/s], slowed in turns, the heading rate-limited."""
    fine = np.linspace(0, chord[-1], 20 * len(chord) + 200)
    arclen = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(spline(fine), axis=0), axis=1))])
    d1, d2 = spline(fine, 1), spline(fine, 2)
    curvature = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.maximum(np.linalg.norm(d1, axis=1), 1e-9) ** 3
    # people slow down in turns: lateral acceleration and turn rate stay bounded
    v_turn = np.minimum(np.sqrt(style.max_lateral_acc / np.maximum(curvature, 1e-9)),
                        style.max_turn_rate / np.maximum(curvature, 1e-9))
    s = np.zeros(n)
    for k in range(1, n):
        v = min(speed[k - 1], np.interp(s[k - 1], arclen, v_turn))
        s[k] = min(s[k - 1] + v * dt, arclen[-1])
    s = gaussian_filter1d(s, sigma=2.0, mode="nearest")      # smooth the speed changes the limit causes
    u = np.interp(s, arclen, fine)
    tangent = spline(u, 1)
    # the body turns at most max_turn_rate: where the path reverses (a cusp, walking speed ~0) the tangent's
    # direction flips within a frame, and the hand held ``reach`` ahead would jump by twice that
    heading = _rate_limited(np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0])), style.max_turn_rate * dt)
    return spline(u), heading


def handheld_trajectory(room, seconds: float, fps: float, seed: int, style: HandheldStyle = HandheldStyle(),
                        pose_error: "PoseErrorModel | None" = None) -> Trajectory:
    """A free-hand scan of ``seconds`` at ``fps`` poses per second in ``room`` (needs ``bounds``, ``walkable``)."""
    if seconds <= 0 or fps <= 0:
        raise ValueError(f"trajectory needs seconds > 0 and fps > 0 (got {seconds}, {fps})")
    rng = np.random.default_rng(seed)
    n = int(round(seconds * fps))
    dt = 1.0 / fps
    t = np.arange(n) * dt

    # speed: wandering in speed_range, eased to zero during pauses (smooth gate)
    lo_v, hi_v = style.speed_range
    speed = lo_v + (hi_v - lo_v) * (0.5 + 0.5 * np.tanh(_smooth_noise(rng, n, dt, 2.0)))
    gate = np.ones(n)
    tp = rng.exponential(style.pause_every / 2)
    while tp < seconds:
        dur = rng.uniform(*style.pause_duration)
        gate *= 1 - np.exp(-0.5 * ((t - tp) / (dur / 2)) ** 4)
        tp += dur + rng.exponential(style.pause_every)
    speed *= gate

    # walking path: waypoints joined by a spline parametrised by (approximate) arc length
    wp = _waypoints(room, rng, hi_v * seconds + 1.0, style.clearance)
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wp, axis=0), axis=1))])
    body, heading = _walk(CubicSpline(chord, wp, bc_type="natural"), chord, speed, style, n, dt)
    hand = body + style.reach * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    if not points_in_polygon(hand, room.floor_polygon).all():
        # the natural spline overshoots between waypoints where the walk doubles back in a narrow room; the
        # shape-preserving interpolant stays within each segment's box of waypoints
        body, heading = _walk(PchipInterpolator(chord, wp), chord, speed, style, n, dt)
        hand = body + style.reach * np.stack([np.cos(heading), np.sin(heading)], axis=1)

    height = rng.uniform(style.height_range[0] + 0.1, style.height_range[1] - 0.1) + 0.08 * _sweep(
        rng, t, 1.0, (4.0, 10.0))
    yaw = heading + np.radians(_sweep(rng, t, style.yaw_sweep, style.sweep_period))
    pitch = np.clip(np.radians(_sweep(rng, t, style.pitch_sweep, style.sweep_period)), -np.radians(style.max_pitch),
                    np.radians(style.max_pitch))
    trem = np.radians(style.tremor_deg)
    yaw = yaw + trem * _smooth_noise(rng, n, dt, 0.15)
    pitch = pitch + trem * _smooth_noise(rng, n, dt, 0.15)
    roll = trem * _smooth_noise(rng, n, dt, 0.15)

    pos = np.empty((n, 3))
    pos[:, :2] = hand
    pos[:, 2] = np.clip(height, *style.height_range)
    pos += style.tremor_m * np.stack([_smooth_noise(rng, n, dt, 0.1) for _ in range(3)], axis=1)

    return _assemble(t, pos, yaw, pitch, roll, dt, pose_error, seed)


@dataclass(frozen=True)
class PoseErrorModel:
    """Phone-like tracking error applied to recorded poses: slow drift (random walk) plus white jitter.

    drift_m_per_sqrt_s [m/sqrt(s)], drift_deg_per_sqrt_s [deg/sqrt(s)] (random-walk strengths),
    jitter_m [m], jitter_deg [deg] (per-pose standard deviations).
    """

    drift_m_per_sqrt_s: float = 0.01
    drift_deg_per_sqrt_s: float = 0.2
    jitter_m: float = 0.002
    jitter_deg: float = 0.2

    def apply(self, world_T_radar, t, seed: int) -> np.ndarray:
        """float64 [F, 4, 4] recorded poses = true poses with error (deterministic given ``seed``)."""
        rng = np.random.default_rng([seed, 0x5EED])
        T = np.array(world_T_radar, dtype=np.float64)
        n = len(T)
        dt = np.diff(t, prepend=t[0])
        walk = lambda s: np.cumsum(rng.standard_normal((n, 3)) * s * np.sqrt(dt)[:, None], axis=0)  # noqa: E731
        dpos = walk(self.drift_m_per_sqrt_s) + rng.standard_normal((n, 3)) * self.jitter_m
        dang = np.radians(walk(self.drift_deg_per_sqrt_s) + rng.standard_normal((n, 3)) * self.jitter_deg)
        T[:, :3, :3] = rotation_zyx(dang[:, 0], dang[:, 1], dang[:, 2]) @ T[:, :3, :3]
        T[:, :3, 3] += dpos
        return T


def wall_scan_trajectory(room, wall: int, seconds: float, fps: float, seed: int, distance: float = 2.0,
                         speed: float = 0.3, height: float = 1.3, pose_error: "PoseErrorModel | None" = None) -> Trajectory:
    """A scan facing one wall: the radar is carried along the wall (polygon edge ``wall``, numbered as in
    ``scenes.builtin``) ``distance`` m in front of it at about ``height``, back and forth over the middle
    60 % of its length at a peak speed of ``speed`` m/s (sinusoidal) starting from its middle, at most 0.9 of
    the room's depth in front of the wall, boresight on the wall's normal with a slow +-10 deg yaw and +-5 deg
    pitch sway and +-5 cm of height (smooth; all randomness from ``seed``). For studies of one wall (what
    lies behind it): ``SimConfig.scan_wall``."""
    if seconds <= 0 or fps <= 0:
        raise ValueError(f"trajectory needs seconds > 0 and fps > 0 (got {seconds}, {fps})")
    poly = np.asarray(room.floor_polygon, float)
    if not 0 <= wall < len(poly):
        raise ValueError(f"scan_wall {wall}: the room's floor polygon has walls 0..{len(poly) - 1}")
    p0, p1 = poly[wall], poly[(wall + 1) % len(poly)]
    length = float(np.linalg.norm(p1 - p0))
    u = (p1 - p0) / length
    outward = np.array([u[1], -u[0]])            # CCW polygon: the interior is on the left of an edge
    distance = min(distance, 0.9 * _inner_depth(poly, p0, p1, -outward))
    rng = np.random.default_rng([seed, 0x3A11])
    n = int(round(seconds * fps))
    dt = 1.0 / fps
    t = np.arange(n) * dt
    half = 0.3 * length
    phase = rng.choice([0.0, np.pi])                                           # from the middle, either way
    s = 0.5 * length + half * np.sin(phase + speed * t / max(half, 1e-6))     # back and forth
    xy = p0 + np.outer(s, u) - distance * outward
    yaw = np.arctan2(outward[1], outward[0]) + np.radians(_sweep(rng, t, 10.0, (3.0, 6.0)))
    pitch = np.radians(_sweep(rng, t, 5.0, (3.0, 6.0)))
    pos = np.column_stack([xy, height + 0.05 * _sweep(rng, t, 1.0, (4.0, 8.0))])
    return _assemble(t, pos, yaw, pitch, np.zeros(n), dt, pose_error, seed)


def _inner_depth(poly, p0, p1, inward) -> float:
    """How far the room reaches from the middle of edge p0-p1 along ``inward`` (to the nearest other edge)."""
    mid = 0.5 * (p0 + p1)
    best = np.inf
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        e = b - a
        m = np.array([[inward[0], -e[0]], [inward[1], -e[1]]])
        if abs(np.linalg.det(m)) < 1e-12:
            continue
        tt, ss = np.linalg.solve(m, a - mid)
        if tt > 1e-6 and -1e-9 <= ss <= 1 + 1e-9:
            best = min(best, tt)
    return float(best) if np.isfinite(best) else 2.0
