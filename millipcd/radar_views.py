"""The views of one radar frame that TI's mmWave demo visualizer shows: range profile, range-Doppler and
range-azimuth heatmaps (``millipcd plot``), for simulated and real captures alike.

Every view starts from the project's range FFT (:func:`millipcd.rangefft.range_spectrum`: Hann window
normalised by its sum) in units of the ADC's full scale, so a complex tone of amplitude A counts reads
``20 log10(A / 2^15)`` dBFS, as in :mod:`millipcd.imaging.adcstats`, whose leakage and noise-floor estimators
are marked on the range profile. Powers are averaged over the frame's loops (and, for range-Doppler, over the
virtual channels), so that the noise floor reads the level of one chirp's bin, as ``noise_floor_dbfs`` does.

Conventions: range [m] is the one-way range of each bin (``range_axis``); radial velocity [m/s] is the rate
of change of range (positive: receding) on bins of ``radar.velocity_resolution`` (the Doppler FFT over the
loops, Hann-windowed, of the chirps of one TX slot); azimuth [deg] is atan2(y, x) in the radar frame
(+x boresight, positive to the left, +y), beamformed over the virtual elements of the array's azimuth row
(``radar.virtual_positions`` at the most common height) with the steering phase exp(+j 4 pi u.v / lambda)
that undoes a reflector's round trip in direction u (the phase backprojection undoes too).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from millipcd.imaging import adcstats
from millipcd.radar import RadarConfig
from millipcd.rangefft import range_axis, range_spectrum

KINDS = ("range", "doppler", "azimuth", "all")


@dataclass
class RadarViews:
    """The arrays behind the pictures of one frame.

    Attributes:
        ranges: float64 [B] one-way range of each bin [m] (B = the capture's samples per chirp).
        profile_dbfs: float64 [V, B] range profile of each virtual channel (TDM slot i, RX j at V index
            i * n_rx + j), power averaged over the loops [dBFS].
        noise_floor_dbfs: thermal noise per bin of one chirp (``adcstats.noise_floor_dbfs``), None with one loop.
        leakage_dbfs, leakage_m: TX-to-RX coupling tone (``adcstats.leakage``): level [dBFS] and range [m].
        velocities: float64 [L] radial velocity of each Doppler bin, ascending, 0 at index L // 2 [m/s].
        doppler_dbfs: float64 [L, B] range-Doppler power averaged over the virtual channels [dBFS].
        angles_deg: float64 [A] azimuth of each beam [deg] (positive to the left, +y).
        azimuth_dbfs: float64 [A, B] range-azimuth power of the azimuth row, averaged over the loops [dBFS].
        frame: index of the frame in its capture.
    """

    ranges: np.ndarray
    profile_dbfs: np.ndarray
    noise_floor_dbfs: float | None
    leakage_dbfs: float
    leakage_m: float
    velocities: np.ndarray
    doppler_dbfs: np.ndarray
    angles_deg: np.ndarray
    azimuth_dbfs: np.ndarray
    frame: int = 0

    @property
    def has_leakage(self) -> bool:
        """Whether the leakage tone stands 6 dB above the noise floor (a simulation without coupling has none:
        ``leakage_dbfs`` is then the strongest noise bin near the radar)."""
        return self.noise_floor_dbfs is None or self.leakage_dbfs > self.noise_floor_dbfs + 6.0

    def peak(self, kind: str, min_range: float = 0.0) -> tuple[float, float]:
        """(range [m], velocity [m/s] or azimuth [deg]) of the strongest cell of the range-Doppler
        (``kind`` "doppler") or range-azimuth ("azimuth") map beyond ``min_range`` [m]; for "range", (range of
        the strongest bin of the channel-mean profile, its level [dBFS])."""
        far = self.ranges >= min_range
        if kind == "range":
            p = _db(np.mean(10 ** (self.profile_dbfs / 10), axis=0))
            k = int(np.argmax(np.where(far, p, -np.inf)))
            return float(self.ranges[k]), float(p[k])
        m, axis = {"doppler": (self.doppler_dbfs, self.velocities),
                   "azimuth": (self.azimuth_dbfs, self.angles_deg)}[kind]
        a, k = np.unravel_index(int(np.argmax(np.where(far[None], m, -np.inf))), m.shape)
        return float(self.ranges[k]), float(axis[a])


def _db(p):
    return 10 * np.log10(np.maximum(p, 1e-30))


def azimuth_row(radar: RadarConfig) -> tuple[np.ndarray, np.ndarray]:
    """(indices int [M] into the virtual channels, positions float64 [M, 3] [m]) of the azimuth row: the
    virtual elements at the most common height, one per distinct position (ISK: TX1 and TX3, 8 elements)."""
    v = radar.virtual_positions
    z = np.round(v[:, 2], 9)
    heights, counts = np.unique(z, return_counts=True)
    row = np.flatnonzero(z == heights[np.argmax(counts)])
    _, first = np.unique(np.round(v[row], 9), axis=0, return_index=True)
    idx = row[np.sort(first)]
    return idx, v[idx]


def _spectrum(x: np.ndarray, radar: RadarConfig) -> tuple[np.ndarray, np.ndarray]:
    """(complex128 [L, V, B] range spectrum in units of full scale, ranges [B] [m]) of one frame [L, T, R, N]."""
    if x.ndim != 4 or x.shape != radar.frame_shape:
        raise ValueError(f"expected one frame {radar.frame_shape} [loop, tx, rx, sample], got shape {x.shape}")
    prof = range_spectrum(x, "hann", full_scale=adcstats.FULL_SCALE)    # [L, T, R, B]
    return prof.reshape(x.shape[0], -1, x.shape[-1]), range_axis(radar)


def range_profile_dbfs(adc, radar: RadarConfig, channel_mean: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(profile float64 [V, B] [dBFS], ranges float64 [B] [m]) of one frame ``adc`` [loop, tx, rx, sample]:
    each virtual channel's power averaged over the loops (``RadarViews.profile_dbfs``); ``channel_mean``: the
    power averaged over the channels too, [B]."""
    prof, ranges = _spectrum(np.asarray(adc), radar)
    power = (np.abs(prof) ** 2).mean(axis=0)
    return _db(power.mean(axis=0) if channel_mean else power), ranges


def radar_views(adc, radar: RadarConfig, frame: int = 0, angles_deg=None) -> RadarViews:
    """Every view of one frame ``adc`` complex [loop, tx, rx, sample] in ADC counts.

    ``angles_deg``: float [A] beam azimuths [deg] (default -90..90 in steps of 1)."""
    x = np.asarray(adc)
    prof, ranges = _spectrum(x, radar)                                  # [L, V, B]
    loops = prof.shape[0]
    power = np.abs(prof) ** 2
    leak_db, leak_bin = adcstats.leakage(x)
    floor = adcstats.noise_floor_dbfs(x) if loops >= 2 else None

    w = np.hanning(loops) if loops > 1 else np.ones(1)
    dop = np.fft.fftshift(np.fft.fft(prof * (w / w.sum())[:, None, None], axis=0), axes=0)   # [L, V, B]
    velocities = (np.arange(loops) - loops // 2) * radar.velocity_resolution

    angles = np.arange(-90.0, 90.5, 1.0) if angles_deg is None else np.asarray(angles_deg, np.float64)
    idx, pos = azimuth_row(radar)
    th = np.deg2rad(angles)
    u = np.stack([np.cos(th), np.sin(th), np.zeros_like(th)], axis=1)               # [A, 3] directions
    steer = np.exp(1j * 4 * np.pi * (u @ pos.T) / radar.wavelength) / len(idx)     # [A, M]
    beams = np.einsum("am,lmb->lab", steer, prof[:, idx])                           # [L, A, B]
    return RadarViews(ranges=ranges, profile_dbfs=_db(power.mean(axis=0)), noise_floor_dbfs=floor,
                      leakage_dbfs=leak_db, leakage_m=float(leak_bin * (ranges[1] - ranges[0])),
                      velocities=velocities, doppler_dbfs=_db((np.abs(dop) ** 2).mean(axis=1)),
                      angles_deg=angles, azimuth_dbfs=_db((np.abs(beams) ** 2).mean(axis=0)), frame=frame)


def plot_capture(capture, frame: int = 0, kind: str = "all", path=None, max_range: float | None = None):
    """Pictures of frame ``frame`` of a capture (a path or an open ``Capture``): ``kind`` one of ``KINDS``.

    ``max_range``: range shown [m] (default: the radar's unambiguous range). Writes ``path`` (PNG) if given.
    Returns ``(matplotlib Figure, RadarViews)``; a frame outside the capture is a ValueError naming it."""
    from millipcd.capture import Capture

    if kind not in KINDS:
        raise ValueError(f"unknown kind {kind!r} (expected one of {', '.join(KINDS)})")
    cap = capture if isinstance(capture, Capture) else Capture.open(capture)
    try:
        n = cap.num_frames
        if not -n <= frame < n:
            raise ValueError(f"{cap.path}: frame {frame} is outside the capture's {n} frame{'s' * (n != 1)}")
        frame = frame % n
        views = radar_views(cap.adc[frame], cap.radar, frame=frame)
        title = f"{Path(cap.path).name}: frame {frame} of {n} ({cap.source}, {cap.radar.name or 'radar'})"
        fig = draw_views(views, cap.radar, kind=kind, title=title, max_range=max_range)
    finally:
        if cap is not capture:
            cap.close()
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=100)
    return fig, views


def draw_views(views: RadarViews, radar: RadarConfig, kind: str = "all", title: str = "",
               max_range: float | None = None):
    """The matplotlib Figure of ``views``: one panel for ``kind`` range/doppler/azimuth, all three for "all"."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds = ["range", "doppler", "azimuth"] if kind == "all" else [kind]
    fig = plt.figure(figsize=(13.0, 9.0) if kind == "all" else (7.2, 5.4), layout="constrained")
    grid = fig.add_gridspec(2, 2, height_ratios=(1.0, 0.85)) if kind == "all" else fig.add_gridspec(1, 1)
    shown = views.ranges <= (max_range or views.ranges[-1]) + 1e-9
    for i, k in enumerate(kinds):
        ax = fig.add_subplot(grid[i])
        {"range": _draw_range, "doppler": _draw_doppler, "azimuth": _draw_azimuth}[k](ax, fig, views, shown, radar)
    if kind == "all":
        _draw_settings(fig.add_subplot(grid[3]), views, radar)
    if title:
        fig.suptitle(title, fontsize=12)
    return fig


def _draw_settings(ax, v: RadarViews, radar: RadarConfig):
    """The panel of figures the pictures depend on, as the demo visualizer lists its configuration."""
    r_pk, p_pk = v.peak("range", min_range=v.leakage_m + 2 * radar.range_bin)
    rd_r, rd_v = v.peak("doppler", min_range=v.leakage_m + 2 * radar.range_bin)
    ra_r, ra_a = v.peak("azimuth", min_range=v.leakage_m + 2 * radar.range_bin)
    floor = "n/a (one loop)" if v.noise_floor_dbfs is None else f"{v.noise_floor_dbfs:.1f} dBFS per bin of one chirp"
    rows = [("sweep centre, slope", f"{radar.center_frequency / 1e9:.2f} GHz, {radar.slope / 1e12:.2f} MHz/us"),
            ("samples/chirp, rate", f"{radar.num_samples}, {radar.sample_rate / 1e6:.3f} Msps"),
            ("range bin, max range", f"{radar.range_bin * 100:.2f} cm, {radar.max_range:.2f} m"),
            ("loops x TX x RX", (f"{radar.num_loops} x {radar.num_tx} x {radar.num_rx} "
                                 f"({radar.num_virtual} virtual, {len(azimuth_row(radar)[0])} in azimuth)")),
            ("velocity bin, max", f"{radar.velocity_resolution:.3f} m/s, \u00b1{radar.max_velocity:.2f} m/s"),
            ("noise floor", floor),
            ("TX-RX leakage", f"{v.leakage_dbfs:.1f} dBFS at {v.leakage_m:.3f} m"
             + ("" if v.has_leakage else " (not above the floor)")),
            ("range peak", f"{r_pk:.3f} m, {p_pk:.1f} dBFS"),
            ("range-Doppler peak", f"{rd_r:.3f} m, {rd_v:+.2f} m/s"),
            ("range-azimuth peak", f"{ra_r:.3f} m, {ra_a:+.0f} deg")]
    ax.axis("off")
    table = ax.table(cellText=[[a, b] for a, b in rows], colWidths=[0.36, 0.64], loc="center", cellLoc="left")
    table.auto_set_font_size(False)
    table.set_fontsize(9.5)
    table.scale(1, 1.6)
    ax.set_title("Configuration and frame figures (peaks: strongest beyond the leakage)")


def _draw_range(ax, fig, v: RadarViews, shown, radar):
    r = v.ranges[shown]
    for c, p in enumerate(v.profile_dbfs):
        ax.plot(r, p[shown], lw=0.7, alpha=0.7, color=f"C{c % 10}" if len(v.profile_dbfs) <= 10 else None,
                label="per channel (TX slot, RX)" if c == 0 else None)
    mean = _db(np.mean(10 ** (v.profile_dbfs / 10), axis=0))
    ax.plot(r, mean[shown], color="k", lw=1.4, label="mean of the channels")
    if v.noise_floor_dbfs is not None:
        ax.axhline(v.noise_floor_dbfs, color="tab:green", ls="--", lw=1.2,
                   label=f"noise floor {v.noise_floor_dbfs:.1f} dBFS")
    what = "TX-RX leakage" if v.has_leakage else "no leakage above the floor; strongest tone"
    ax.plot([v.leakage_m], [v.leakage_dbfs], marker="v", ms=9, color="tab:red", ls="none",
            label=f"{what} {v.leakage_dbfs:.1f} dBFS at {v.leakage_m:.2f} m")
    ax.set(xlabel="range [m]", ylabel="power [dBFS]", title="Range profile (mean over loops)", xlim=(0, r[-1]))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best", framealpha=0.85)


def _limits(m, span: float = 60.0):
    """Colour range [dB]: from just under the median (the floor) to the maximum, at most ``span`` dB."""
    hi = float(np.max(m))
    return max(float(np.median(m)) - 3.0, hi - span), hi


def _draw_doppler(ax, fig, v: RadarViews, shown, radar):
    m = v.doppler_dbfs[:, shown]
    dv = radar.velocity_resolution
    lo, hi = _limits(m)
    im = ax.pcolormesh(v.ranges[shown], v.velocities, m, shading="nearest", cmap="turbo", vmin=lo, vmax=hi)
    fig.colorbar(im, ax=ax, label="power [dBFS]", shrink=0.85)
    ax.set(xlabel="range [m]", ylabel="radial velocity [m/s] (+ receding)",
           title=f"Range-Doppler ({dv:.3g} m/s bins, \u00b1{radar.max_velocity:.2f} m/s)",
           ylim=(v.velocities[0] - dv / 2, v.velocities[-1] + dv / 2))


def _draw_azimuth(ax, fig, v: RadarViews, shown, radar):
    """Top view as TI's visualizer draws it, in metres, with rays every 30 degrees of azimuth."""
    m = v.azimuth_dbfs[:, shown]
    r = v.ranges[shown]
    th = np.deg2rad(v.angles_deg)[:, None]
    lo, hi = _limits(m, span=40.0)   # angle sidelobes of 8 elements are -13 dB: a narrower span shows targets
    im = ax.pcolormesh(r[None] * np.sin(th), r[None] * np.cos(th), m, shading="gouraud", cmap="turbo",
                       vmin=lo, vmax=hi)
    for deg in range(-60, 61, 30):
        t = np.deg2rad(deg)
        ax.plot([0, r[-1] * np.sin(t)], [0, r[-1] * np.cos(t)], color="w", lw=0.6, alpha=0.6)
        ax.text(1.03 * r[-1] * np.sin(t), 1.03 * r[-1] * np.cos(t), f"{deg:+d}\u00b0" if deg else "0\u00b0",
                ha="center", va="bottom", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlim(r[-1] * 1.05, -r[-1] * 1.05)    # +y (left) on the left, as the radar sees it
    ax.set_ylim(0, r[-1] * 1.08)
    ax.set(xlabel="y [m] (left +, TI's x is right +)", ylabel="x [m] (boresight)",
           title="Range-azimuth (mean over loops), azimuth [deg]")
    fig.colorbar(im, ax=ax, label="power [dBFS]", shrink=0.85)
