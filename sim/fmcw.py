"""FMCW synthesis: traced returns -> IF samples of every chirp, TX and RX (vectorised torch).

Signal model (TI sign convention: targets at positive beat frequency). The mixer output of a return with
delay tau and complex amplitude a (Sionna's ``paths.a``, which excludes the delay phase) is

    x(t) = conj(a) * g_tx * g_rx * sqrt(P_tx) * exp(+j 2 pi (f_s tau + S tau t - S tau^2 / 2))

with t measured from the ramp start (t = adc_start_time + n / fs), f_s the ramp start frequency and S
the slope: TX times the conjugate of RX. ``conj(a)`` because the mixer conjugates the received wave.

Delays are per chirp and per antenna: each TX and RX sits at its true place in the world at the time of
its chirp (pose + velocity * t), so motion within a frame (Doppler) and the virtual-array phase come out of
the geometry. How a return's delay changes when the radar moves is set by its two end segments (see
``ReturnPaths``). The fast-time beat frequency of each return is taken per virtual channel at the
frame centre (a hand moves well under a millimetre within a frame); the carrier phase is exact per chirp
and antenna. ``exact=True`` drops that approximation (slower, used to check it).

Scale: the IF is in sqrt(W) at the mixer, thermal noise is k T0 F fs per complex sample (complex sampling
at fs), and ``FrontEnd.adc_noise_rms`` counts of noise set the gain into the signed 16-bit ADC, which
rounds and clips I and Q. What a real receiver adds (the IF high-pass filter, TX-to-RX leakage, a
static floor, DC offset, I/Q imbalance, the antenna pattern in both planes) is ``sim.receiver.Receiver``,
carried in ``FrontEnd``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from millipcd.radar import C, RadarConfig
from sim.receiver import Receiver, ReceiverModel, hpf_response, pattern_power

K_BOLTZMANN = 1.380649e-23  # [J/K]
T0 = 290.0  # reference temperature of the noise figure [K]

SPECULAR, DIFFUSE, REFRACTION = 1, 2, 4  # interaction bits (= sionna.rt.constants.InteractionType)
THROUGH_WALL = 8  # not Sionna's: a path added by ``sim.hidden`` that crosses walls (image return, hidden scatter)
CROSSES_WALL = REFRACTION | THROUGH_WALL
# columns of the capture's sim/path_counts and sim/path_power (HDF5 attribute ``columns``); the first three
# partition the paths: specular (no diffuse interaction, no wall crossed), diffuse (a diffuse interaction, no
# wall crossed), through_wall (crossed a wall: Sionna's refracted paths, sim.hidden's image returns and
# hidden diffuse scatter)
PATH_STATS_COLUMNS = ("specular", "diffuse", "through_wall", "total")


@dataclass
class ReturnPaths:
    """Monostatic returns traced from one radar position, world frame.

    Each path leaves the radar towards its first anchor and comes back from its last anchor (anchors are
    the first/last interaction points that are not a refraction: refraction in Sionna's thin-slab model does
    not bend the ray). An end at a diffuse (or sensing) point is fixed in the world, so its segment length
    is the distance to the antenna; an end at a specular point slides along its plane as the radar moves,
    so its length is linear in the antenna position (exact for a plane; total delay correct to first order).

    Attributes:
        a: complex64 [P] amplitude with isotropic unit-gain antennas, no delay phase (Sionna ``paths.a``).
        tau: float64 [P] round-trip delay from ``origin`` [s].
        origin: float64 [3] where the paths were traced from [m].
        first, last: float64 [P, 3] first and last anchor points [m].
        first_slides, last_slides: bool [P] that end is specular (slides with the radar).
        kind: uint8 [P] OR of the interaction bits along the path (SPECULAR | DIFFUSE | REFRACTION), plus
            THROUGH_WALL on the paths ``sim.hidden`` adds behind walls.
        depth: int8 [P] number of interactions.
    """

    a: np.ndarray
    tau: np.ndarray
    origin: np.ndarray
    first: np.ndarray
    last: np.ndarray
    first_slides: np.ndarray
    last_slides: np.ndarray
    kind: np.ndarray
    depth: np.ndarray

    def __len__(self):
        return int(self.a.shape[0])

    def select(self, mask) -> "ReturnPaths":
        """The paths where ``mask`` (bool [P]) is True."""
        m = np.asarray(mask, dtype=bool)
        return ReturnPaths(self.a[m], self.tau[m], self.origin, self.first[m], self.last[m],
                           self.first_slides[m], self.last_slides[m], self.kind[m], self.depth[m])

    @staticmethod
    def concat(parts: list["ReturnPaths"], origin) -> "ReturnPaths":
        cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
        return ReturnPaths(cat("a"), cat("tau"), np.asarray(origin, float), cat("first"), cat("last"),
                           cat("first_slides"), cat("last_slides"), cat("kind"), cat("depth"))

    @staticmethod
    def point_scatterers(points, amplitudes, origin) -> "ReturnPaths":
        """Single-bounce returns from fixed points (float [P, 3] [m]) with complex ``amplitudes`` [P]."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        o = np.asarray(origin, dtype=np.float64)
        n = len(pts)
        return ReturnPaths(np.asarray(amplitudes, np.complex64).reshape(n), 2 * np.linalg.norm(pts - o, axis=1) / C,
                           o, pts, pts.copy(), np.zeros(n, bool), np.zeros(n, bool),
                           np.full(n, DIFFUSE, np.uint8), np.ones(n, np.int8))

    def categories(self) -> dict[str, np.ndarray]:
        """bool [P] masks by ``PATH_STATS_COLUMNS``: specular, diffuse and through_wall partition the paths."""
        wall = (self.kind & CROSSES_WALL) > 0
        diffuse = (self.kind & DIFFUSE) > 0
        return {"specular": ~wall & ~diffuse, "diffuse": ~wall & diffuse, "through_wall": wall,
                "total": np.ones(len(self), bool)}

    def stats(self) -> dict[str, np.ndarray]:
        """Per-frame statistics for the capture's ``sim/`` group: counts and power by interaction type.

        ``path_counts`` int32 [4] and ``path_power`` float32 [4] (sum |a|^2), columns ``PATH_STATS_COLUMNS``:
        specular (no diffuse interaction, no wall crossed), diffuse (a diffuse interaction, no wall crossed),
        through_wall (crossed a wall: refracted, image return or hidden scatter), total (all paths).
        """
        p = np.abs(self.a.astype(np.complex128)) ** 2
        cat = self.categories()
        masks = [cat[c] for c in PATH_STATS_COLUMNS]
        return {"path_counts": np.array([m.sum() for m in masks], np.int32),
                "path_power": np.array([p[m].sum() for m in masks], np.float32)}


@dataclass(frozen=True)
class FrontEnd:
    """RF front end and ADC (defaults: IWR6843 datasheet-like values; noise calibrated on real recordings).

    tx_power_dbm: TX output power [dBm]. noise_figure_db: RX noise figure [dB].
    antenna_gain_dbi: boresight gain of each patch element [dBi]. With ``receiver.pattern`` (default) the
    power pattern is separable, -3 dB at the receiver's azimuth and elevation half-power angles
    (``sim.receiver.pattern_power``); without it, the symmetric G(theta) = G0 cos^q(theta) in front (q from
    G0 = 2 (q + 1), a lossless cos^q pattern). Either has a floor of ``back_lobe_db`` below G0 behind.
    adc_noise_rms: thermal noise per I or Q in ADC counts at the radar's sample rate (sets the gain); the
    default 6.7 is the real boards' 4.97 counts at 4 Msps scaled to the preset's 7.2 Msps
    (``sim.receiver.noise_rms_for``). adc_bits: ADC word (signed).
    receiver: the real receiver's impairments (``sim.receiver.Receiver``: IF high-pass filter, leakage, static
    floor, DC, I/Q imbalance, antenna pattern; all on by default; ``Receiver.off()`` for the ideal receiver).
    """

    tx_power_dbm: float = 12.0
    noise_figure_db: float = 12.0
    antenna_gain_dbi: float = 6.0
    back_lobe_db: float = -25.0
    adc_noise_rms: float = 6.7
    adc_bits: int = 16
    receiver: Receiver = field(default_factory=Receiver)

    @property
    def noise_power(self) -> float:
        """Complex noise power per sample at the mixer, k T0 F (fs folded in by the caller) [W/Hz]."""
        return K_BOLTZMANN * T0 * 10 ** (self.noise_figure_db / 10)


def antenna_amplitude(directions, front_end: FrontEnd = FrontEnd()):
    """Field (amplitude) gain sqrt(G) of one patch element towards radar-frame ``directions`` [..., 3] (+x)."""
    d = torch.as_tensor(directions)
    g0 = 10 ** (front_end.antenna_gain_dbi / 10)
    floor = g0 * 10 ** (front_end.back_lobe_db / 10)
    if front_end.receiver.pattern:
        return torch.sqrt(pattern_power(d, front_end.receiver, g0, floor))
    cos = d[..., 0] / torch.linalg.norm(d, dim=-1).clamp_min(1e-12)
    q = max(g0 / 2 - 1, 0.0)
    g = g0 * cos.clamp_min(0) ** q
    return torch.sqrt(g.clamp_min(floor))


def segment_lengths(anchor, traced_len, slides, origin, antenna):
    """Length [m] from antenna positions to a path end.

    anchor float64 [P, 3], traced_len float64 [P] (length from ``origin``), slides bool [P],
    origin float64 [3], antenna float64 [..., 3] -> float64 [..., P].
    Written with matrix products (|a - q|^2 = |a|^2 - 2 a.q + |q|^2; float64 keeps it exact to ~1e-14 m).
    """
    return _PathEnd(anchor, traced_len, slides, origin).lengths(antenna)


class _PathEnd:
    """One end of every path, with what ``lengths`` needs from it precomputed (it is reused every frame)."""

    def __init__(self, anchor, traced_len, slides, origin):
        self.anchor, self.slides = anchor, slides                              # [P, 3], bool [P]
        self.anchor_sq = (anchor * anchor).sum(-1)                             # [P]
        self.u = (anchor - origin) / traced_len[:, None].clamp_min(1e-9)       # traced direction, unit [P, 3]
        self.slide_base = traced_len + (origin @ self.u.T)                     # [P]

    def lengths(self, antenna):
        """float64 [..., P]: length from antenna positions float64 [..., 3] to this end (see segment_lengths)."""
        q = antenna.reshape(-1, 3)                                                         # [Q, 3]
        aq = q @ self.anchor.T                                                             # [Q, P]
        fixed = torch.sqrt((self.anchor_sq - 2 * aq + (q * q).sum(-1, keepdim=True)).clamp_min(0))
        sliding = self.slide_base - q @ self.u.T                                           # plane slides: linear
        out = torch.where(self.slides, sliding, fixed)
        return out.reshape(antenna.shape[:-1] + (self.anchor.shape[0],))


def _frac(x):
    """x - floor(x), in [0, 1): ``torch.remainder(x, 1.0)``'s values (the same correctly rounded x - floor(x)), in
    about a fifth of its time (remainder divides)."""
    return x - torch.floor(x)


def _powers(cycles, count, out=None):
    """complex64 [..., count, P]: z^k for k < count, z = exp(j 2 pi cycles) (cycles float64 [..., P] in [0, 1));
    written into ``out`` when given.

    By doubling (z^(k + m) = z^k z^m for m = 1, 2, 4, ...): each entry carries at most log2(count)
    float32 roundings, fewer than a cumulative product's count - 1, in log2(count) contiguous steps."""
    ang = (2 * np.pi * cycles).to(torch.float32)
    z = torch.polar(torch.ones_like(ang), ang)
    shape = cycles.shape[:-1] + (count, cycles.shape[-1])
    out = torch.empty(shape, dtype=torch.complex64, device=cycles.device) if out is None else out.view(shape)
    out[..., 0, :] = 1.0
    m = 1
    while m < count:
        k = min(m, count - m)
        torch.mul(out[..., :k, :], z[..., None, :], out=out[..., m:m + k, :])
        z = z * z
        m *= 2
    return out


@dataclass
class _Prepared:
    """Per-path tensors of one ``ReturnPaths`` on the synthesiser's device (shared by a block's frames)."""

    paths: ReturnPaths
    origin: torch.Tensor       # float64 [3]
    first: _PathEnd
    last: _PathEnd
    middle: torch.Tensor       # float64 [P] traced length between the two end segments [m]
    amp: torch.Tensor          # complex128 [P] conj(a) sqrt(P_tx)


class Synthesizer:
    """IF samples of one frame from ``ReturnPaths`` and the radar's trajectory within that frame.

    ``device``: torch device of the synthesis ("cpu", "cuda"; None: ``sim.device.torch_device()``). The
    thermal noise and ADC model always run on the CPU with the CPU generator, so a seed gives the same noise
    on any device. The paths of the last frame are kept prepared for the next (a block of frames shares
    them): do not modify a ``ReturnPaths``' arrays in place between frames.
    """

    def __init__(self, radar: RadarConfig, front_end: FrontEnd = FrontEnd(), device=None):
        from sim.device import torch_device

        self.radar, self.fe = radar, front_end
        self.device = torch.device(device) if device is not None else torch_device()
        r = radar
        dev = self.device
        self.tx_local = torch.as_tensor(r.tx_positions[list(r.tx_order)], device=dev)  # [T, 3] slot order
        self.rx_local = torch.as_tensor(r.rx_positions, device=dev)                    # [R, 3]
        # time of the middle of each chirp's sampling window from the frame start [s], [L, T]
        self.t_chirp = torch.as_tensor(r.chirp_start_times() + r.adc_start_time + r.num_samples / (2 * r.sample_rate),
                                       device=dev)
        self.n_over_fs = torch.arange(r.num_samples, dtype=torch.float64, device=dev) / r.sample_rate  # [N] [s]
        self.amp_scale = np.sqrt(1e-3 * 10 ** (front_end.tx_power_dbm / 10))               # sqrt(P_tx) [sqrt(W)]
        self.noise_sigma = np.sqrt(front_end.noise_power * r.sample_rate)                  # complex rms [sqrt(W)]
        self.counts_per_unit = front_end.adc_noise_rms * np.sqrt(2) / self.noise_sigma     # per-I/Q rms -> counts
        self.receiver = ReceiverModel(front_end.receiver, radar, full_scale=2.0 ** (front_end.adc_bits - 1))
        n = r.num_samples
        # N = N1 * N2 for the factorised beat tone; N1 = 8 (4 loops) or 4 (>= 8 loops) measured fastest
        want = 8 if r.num_loops < 8 else 4
        self._n1 = want if n % want == 0 else max(d for d in range(1, int(np.sqrt(n)) + 1) if n % d == 0)
        self._prepared: _Prepared | None = None
        self._buf: dict | None = None

    def _prepare(self, paths: ReturnPaths) -> _Prepared:
        p = self._prepared
        if p is not None and p.paths is paths:
            return p
        dev = self.device
        f64 = {"dtype": torch.float64, "device": dev}
        o = torch.as_tensor(paths.origin, **f64)
        first = torch.as_tensor(paths.first, **f64)
        last = torch.as_tensor(paths.last, **f64)
        d_first = torch.linalg.norm(first - o, dim=-1)
        d_last = torch.linalg.norm(last - o, dim=-1)
        middle = torch.as_tensor(paths.tau, **f64) * C - d_first - d_last
        amp = torch.as_tensor(np.conj(paths.a).astype(np.complex128), device=dev) * self.amp_scale
        ends = (_PathEnd(first, d_first, torch.as_tensor(paths.first_slides, device=dev), o),
                _PathEnd(last, d_last, torch.as_tensor(paths.last_slides, device=dev), o))
        self._prepared = _Prepared(paths, o, *ends, middle, amp)
        return self._prepared

    def _buffers(self, P: int) -> dict[str, torch.Tensor]:
        """Work arrays of the beat tables and the left factor for P paths, reused from frame to frame
        (allocating ~5 MB afresh every frame costs more than filling it)."""
        if self._buf is None or self._buf["P"] != P:
            L, T, R, N = self.radar.frame_shape
            n1 = self._n1
            new = lambda *shape: torch.empty(shape, dtype=torch.complex64, device=self.device)  # noqa: E731
            self._buf = {"P": P, "e1": new(T, R, n1, P), "e2": new(T, R, N // n1, P), "x": new(T, R, L, n1, P)}
        return self._buf

    def delays(self, paths: ReturnPaths, tx_world, rx_world):
        """Round-trip delays [s]: tx_world float64 [..., 3], rx_world float64 [..., 3] -> float64 [..., P]."""
        p = self._prepare(paths)
        return (p.first.lengths(tx_world) + p.last.lengths(rx_world) + p.middle) / C

    def clean_frame(self, paths: ReturnPaths, world_T_radar, velocity=(0.0, 0.0, 0.0), exact: bool = False):
        """Noise-free IF, complex64 [loop, tx, rx, sample] in sqrt(W) at the mixer, a CPU tensor (computed on
        ``self.device``).

        world_T_radar: float64 [4, 4] pose at the frame start; velocity: float64 [3] world [m/s] (constant
        over the frame; the orientation is held fixed within a frame).
        """
        return self._clean_frame(paths, world_T_radar, velocity, exact).cpu()

    def _clean_frame(self, paths: ReturnPaths, world_T_radar, velocity, exact: bool):
        r = self.radar
        L, T, R, N = r.frame_shape
        dev = self.device
        if len(paths) == 0:
            return torch.zeros((L, T, R, N), dtype=torch.complex64, device=dev)
        p = self._prepare(paths)
        pose = torch.as_tensor(np.asarray(world_T_radar), dtype=torch.float64, device=dev)
        rot, pos = pose[:3, :3], pose[:3, 3]
        v = torch.as_tensor(np.asarray(velocity, dtype=np.float64), device=dev)
        centre = pos[None, None, :] + self.t_chirp[..., None] * v                       # [L, T, 3]
        tx_w = centre + self.tx_local @ rot.T                                           # [L, T, 3]
        rx_w = centre[:, :, None, :] + (self.rx_local @ rot.T)[None, None]              # [L, T, R, 3]
        mid = pos + v * float(self.t_chirp.mean())
        tx_m = mid + self.tx_local @ rot.T                                              # [T, 3]
        rx_m = mid + self.rx_local @ rot.T                                              # [R, 3]
        # each TX / RX position once (the chirps' and the frame centre's), then broadcast to the channels
        s1 = p.first.lengths(torch.cat([tx_w.reshape(-1, 3), tx_m]))                   # [L T + T, P]
        s2 = p.last.lengths(torch.cat([rx_w.reshape(-1, 3), rx_m]))                    # [L T R + R, P]
        s1_w, s1_m = s1[:L * T].reshape(L, T, 1, -1), s1[L * T:][:, None]
        s2_w, s2_m = s2[:L * T * R].reshape(L, T, R, -1), s2[L * T * R:][None]
        tau = (s1_w + s2_w + p.middle) / C                                              # [L, T, R, P]
        tau_ref = (s1_m + s2_m + p.middle) / C                                          # [T, R, P] frame centre

        # Antenna pattern from the radar centre at the frame centre towards each end of each path.
        ends = torch.cat([torch.where(p.first.slides[:, None], p.first.anchor - p.origin, p.first.anchor - mid),
                          torch.where(p.last.slides[:, None], p.last.anchor - p.origin, p.last.anchor - mid)]) @ rot
        g = antenna_amplitude(ends, self.fe)                                            # [2 P]
        P = len(paths)
        amp = p.amp * (g[:P] * g[P:])                                                   # [P]

        f0 = r.sampling_start_frequency
        S = r.slope
        if exact:
            # carrier phase in cycles, reduced mod 1 in float64 before going to float32 (f0 tau ~ 1e3 cycles)
            cycles = torch.remainder(f0 * tau - 0.5 * S * tau * tau, 1.0)
            beat = torch.remainder(S * tau[..., None] * self.n_over_fs, 1.0)            # [L, T, R, P, N]
            phase = 2 * np.pi * (cycles[..., None] + beat)
            a = amp * hpf_response(S * tau, r) if self.fe.receiver.hpf else amp                 # [L, T, R, P]
            x = (a[..., None] * torch.polar(torch.ones_like(phase), phase)).sum(-2)
            return x.to(torch.complex64)
        # Beat tone per virtual channel at the frame centre, exp(j theta n) with n = N1 n2 + n1 factorised
        # as exp(j theta n1) exp(j theta N1 n2): two short tables (powers of one phasor each) and a batched
        # matmul instead of P*N sincos.
        # Carrier phase per chirp. The exact phase of sample n is f0 tau - S tau^2 / 2 + S tau t_n (t_n = n / fs
        # from the first sample) = f_c tau - S tau^2 / 2 + S tau (t_n - t_mid), f_c the frequency at the centre of
        # the sampled ramp (t_mid = (N - 1) / (2 fs)). With the beat held at tau_ref the last term is
        # S tau_ref (t_n - t_mid): the chirp-to-chirp (Doppler, motion) phase runs at f_c, and for tau = tau_ref
        # it is the exact phase (a static target is unchanged). Reduced mod 1 in float64 (f_c tau ~ 1e3 cycles).
        # laid out [T, R, L, P] and [T, R, N1 | N2, P] so that every elementwise step runs over contiguous P
        t_mid = (N - 1) / (2 * r.sample_rate)
        tau = tau.permute(1, 2, 0, 3)                                                   # [T, R, L, P]
        cycles = _frac(r.center_frequency * tau - 0.5 * S * tau * tau - S * tau_ref[:, :, None] * t_mid)
        phase = (2 * np.pi * cycles).to(torch.float32)
        a_lp = amp.to(torch.complex64) * torch.polar(torch.ones_like(phase), phase)    # [T, R, L, P]
        if self.fe.receiver.hpf:    # each return is a tone at its beat S tau_ref: the IF filter is H(S tau_ref)
            a_lp = a_lp * hpf_response(S * tau_ref, r).to(torch.complex64)[:, :, None, :]
        n1_len = self._n1
        cyc_per_sample = S * tau_ref / r.sample_rate                                    # [T, R, P]
        buf = self._buffers(P)
        e1 = _powers(_frac(cyc_per_sample), n1_len, buf["e1"])                          # [T, R, N1, P]
        e2 = _powers(_frac(cyc_per_sample * n1_len), N // n1_len, buf["e2"])            # [T, R, N2, P]
        x = torch.mul(a_lp[:, :, :, None, :], e1[:, :, None], out=buf["x"])             # [T, R, L, N1, P]
        y = torch.bmm(x.view(T * R, L * n1_len, P), e2.view(T * R, -1, P).transpose(1, 2))  # [T R, L N1, N2]
        y = y.reshape(T, R, L, n1_len, -1).transpose(-1, -2).reshape(T, R, L, N)       # n = N1 n2 + n1
        return y.permute(2, 0, 1, 3).contiguous()

    def to_adc(self, clean, generator: torch.Generator | None = None, noise: bool = True):
        """Mixer IF (complex [..., sample] in sqrt(W); [loop, tx, rx, sample] for a frame) -> ADC counts:
        + the receiver's TX-to-RX leakage and static floor, + thermal noise, I/Q imbalance, DC offset
        (``FrontEnd.receiver``, ``sim.receiver``), 16-bit rounding and clipping of I and Q. Random parts:
        the board-fixed ones from ``receiver.seed``, the rest from ``generator`` (floor's per-frame part
        first, then the thermal noise). Returns complex64 of integer-valued I/Q."""
        x = torch.as_tensor(clean).to(torch.complex64) * self.counts_per_unit

        def thermal(x):
            if not noise:
                return x
            sigma = self.fe.adc_noise_rms
            re = torch.randn(x.shape, generator=generator, dtype=torch.float32)
            im = torch.randn(x.shape, generator=generator, dtype=torch.float32)
            return x + torch.complex(re, im) * sigma

        x = self.receiver.apply(x, generator, thermal)
        full = 2 ** (self.fe.adc_bits - 1)
        re = torch.round(x.real).clamp(-full, full - 1)
        im = torch.round(x.imag).clamp(-full, full - 1)
        return torch.complex(re, im)

    def frame(self, paths: ReturnPaths, world_T_radar, velocity=(0.0, 0.0, 0.0),
              generator: torch.Generator | None = None, noise: bool = True, exact: bool = False) -> np.ndarray:
        """One frame of ADC data, complex64 [loop, tx, rx, sample] (integer-valued counts)."""
        return self.to_adc(self.clean_frame(paths, world_T_radar, velocity, exact), generator, noise).numpy()
