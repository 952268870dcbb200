"""What a real IWR6843ISK receiver adds to the ideal IF: one frozen dataclass, ``Receiver``, carried in
``sim.fmcw.FrontEnd.receiver`` (so in ``SimConfig.front_end`` and in a simulated capture's provenance).

Every part can be switched off on its own; all are on by default. In ``Synthesizer.to_adc`` the order is
the hardware's: ideal IF (+ antenna pattern and IF high-pass filter, applied per path in ``clean_frame``)
+ static floor (shaped by the same filter) + TX-to-RX leakage + thermal noise -> I/Q imbalance of the mixer
-> DC offset -> rounding and clipping of the 16-bit ADC.

Calibration (``benchmarks/real_vs_sim.py`` prints every figure, real against simulated; the statistics are
``millipcd.imaging.adcstats``). Two real recordings:
``iwr6843isk_dca1000_mmwave_eyes`` ("eyes": one frame, 85 loops x 3 TX x 4 RX x 512 samples at 4 Msps; the
last 3 samples of each chirp are corrupt and left out) and ``iwr6843isk_sar_grid_zhuoming34`` ("grid": 192
positions, 32 loops x 2 TX x 4 RX x 256 samples at 2.047 Msps).

- ``hpf``: the IF chain's two high-pass filters (``hpf_response``), corners from the radar configuration
  (``RadarConfig.hpf1_corner`` / ``hpf2_corner``: profileCfg's hpfCornerFreq1 codes 0-3 = 175, 235, 350,
  700 kHz, hpfCornerFreq2 codes 0-3 = 350, 700, 1400, 2800 kHz, mmWave SDK mmwavelink ``rl_sensor.h``,
  ``rlProfileCfg_t``; the IWR6843 datasheet SWRS219, "Receive subsystem": a band-pass IF chain with
  configurable lower cutoff frequencies above 175 kHz). Each is modelled as a first-order (one-pole) high
  pass, H(f) = prod_i (j f / fc_i) / (1 + j f / fc_i): TI documents the corners, not the orders, and one
  pole per stage is the AC-coupling the corner names (docs/simulator_realism.md, "IF high-pass filter", for
  what the real profiles say). A return is a tone at its beat frequency S tau, so the filter is exact per
  path as the complex factor H(S tau) on its amplitude (at the frame centre's delay of each channel); the
  filter's settling at the start of each chirp is ignored (its time constants, 1/(2 pi fc) <= 0.9 us, are
  under the adcStartTime of the ISK's configurations, 3-6 us). The ``floor`` is shaped by |H| over the range
  bins (it stands for the scene's phase-noise skirts and unresolved clutter, which enter at the antenna);
  the leakage, the thermal noise, DC and the I/Q image are not: the leakage level was measured on filtered
  real data (``leakage_dbfs`` is the post-filter level, i.e. the pre-filter tone times |H| at its beat),
  and the noise is white on the real boards down to the first bins (the IF amplifier and the ADC, after
  the filter). Targets copied from real (filtered) profiles must be divided by |H(f_beat)| to be put in
  before the filter (``benchmarks/real_vs_sim.py`` does so).
- ``leakage``: a tone at the delay of ``leakage_range`` (the beat of a reflector that far; the board's
  TX-to-RX coupling path). Zero-padded (x16) Hann spectrum of the loops' mean (``adcstats.leakage``):
  eyes, peak at bin 2.56 of 0.0392 m = 0.101 m, -59.3 dBFS (power mean over the 12 channels; channels
  from -51.5 to -72.8 dBFS, 5.8 dB standard deviation in dB: ``leakage_spread_db``); grid (another board),
  bin 2.31 of 0.0400 m = 0.092 m, -59.9 dBFS (channels -53 to -73 dBFS). The two agree within 9 mm and
  0.6 dB: the defaults are their means, 0.097 m and -59.6 dBFS. Each channel's tone has its own phase and
  level (board-fixed, from ``seed``), levels log-normal with the power mean kept at ``leakage_dbfs``.
- ``floor``: a range-spread (white over the samples) complex Gaussian component, identical in every loop
  of a frame, so that the loops' coherent sum does not average it down (thermal noise drops by
  10 log10(L)). Its power is ``floor_dbc`` relative to the frame's mean clean-signal power per sample (a
  floor that scales with what the radar sees, as phase-noise skirts and unresolved clutter do).
  Eyes: the coherent profile's median bin is -95.1 dBFS, 5.3 dB above thermal (-100.4 dBFS per bin), its
  per-chirp peak/median 37.8 dB and after 85 loops 39.6 dB: with the scene of the benchmark (the real
  profile's peaks as point targets) -17.3 dBc reproduced the median within 0.1 dB without the IF filter
  (docs/simulator.md); the filter's shaping lowers the median bin by 0.6 dB (its second corner still takes
  0.5 dB at 1 MHz), so with it the default is -16.7 dBc (median within 0.1 dB again). Slow variation:
  ``floor_variation`` of its power is drawn afresh for every frame (from the per-frame generator), the
  rest is a board-fixed pattern (from ``seed``). Grid: the coherent spectra (bins beyond the wall, 4-10 m)
  of neighbouring positions, 2.4 mm apart, correlate 0.79-0.93 (median 0.87): 1 - 0.87^2 = 0.25 of the
  power changes per such step. The grid's own floor is higher (-77 dBFS median, 24 dB over thermal): its
  office scene is cluttered within 3.2 m; that part of a floor comes from the scene, which the ray tracer
  models, not from the receiver.
- ``dc``: a complex offset per channel of modulus ``dc_counts`` (board-fixed phase). Eyes: the channels'
  complex means are 3.5-12.3 counts (mean modulus 7.1, with the corrupt samples left out; with them 34.5,
  which is what an uncorrected importer shows); part of that is the leakage tone's rectangular-window
  sidelobe at DC. ``dc_counts`` = 5.0 is what, with the simulated leakage, gives 7.3 on the eyes
  configuration and 4.7 on the grid's (real 7.1 and 5.4: both within 25 %).
- ``iq``: the mixer's Q branch has gain 1 + ``iq_gain`` and is ``iq_phase_deg`` off quadrature:
  I' = I, Q' = (1 + g)(Q cos phi + I sin phi), image / signal = (1 + G^2 - 2 G cos phi) / (1 + G^2 + 2 G cos phi),
  G = 1 + g (``adcstats.iq_image_ratio_db``). Eyes, per channel (means removed): std(Q)/std(I) - 1 has rms
  0.015 over the 12 channels, corr(I, Q) rms 0.011 (rad); the blind (circularity) image estimate is
  -41.1 dB (-40.4 before the estimator's noise bias is removed); g = 0.015, phi = 0.63 deg give -40.7 dB.
  The grid's board reads -34.3 dB: boards differ by more than the 3 dB target, so the default follows
  the eyes board (the configuration of the 3-TX preset) and the grid misses by ~2 dB beyond 3 dB;
  ``Receiver.with_image_db`` calibrates another board from its own blind estimate (the benchmark's
  ``image_db_board`` row: read back within 0.4 dB on both boards).
- ``pattern``: each patch element's power pattern G0 cos^qa(az) cos^qe(el) (separable in the radar frame's
  azimuth atan2(y, x) and elevation atan2(z, hypot(x, y))), q = ln 0.5 / ln cos(theta_3dB), so -3 dB one-way
  at ``az_half_power_deg`` and ``el_half_power_deg``; floor ``FrontEnd.back_lobe_db`` behind. Source: TI
  measures the ISK's radiation pattern (TX and RX together) with a corner reflector from -60 to 60 deg in
  azimuth and only -30 to 30 deg in elevation (TI E2E thread 821216, "IWR6843ISK: Radiation pattern
  measurement", referring to the mmWaveICBoost and Antenna Module User's Guide figures 41-46), and TI
  quotes fields of view as the 6 dB beamwidth of the TX x RX pattern (Radar Toolbox reference-design
  table), i.e. -3 dB one-way; the project's ``FIELD_OF_VIEW_DEG`` is (60, 30). No TI page in the search
  corpus gave the ISK's elevation beamwidth as a number: 30 deg is that convention applied to the
  measured span, not a read-off figure. (The boresight gain stays ``FrontEnd.antenna_gain_dbi``.)
- thermal noise (``FrontEnd.adc_noise_rms``): eyes 4.97 counts per I/Q at 4 Msps, grid 3.24 at 2.047 Msps
  (loop-to-loop differences): proportional to sqrt(fs) within 10 % (same 30 dB RX gain): 6.7 counts at the
  preset's 7.2 Msps (``noise_rms_for``).

Random parts are deterministic: board-fixed parts from ``seed`` alone, per-frame parts from the generator
passed to ``to_adc`` (``sim.simulate`` passes one per frame), so a resumed simulation gives the same file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import torch
from scipy.optimize import brentq

from millipcd.imaging.adcstats import iq_image_ratio_db
from millipcd.radar import C

# thermal noise per I/Q [counts] measured on the eyes recording at 4 Msps (see the module docstring)
NOISE_RMS_AT_4MSPS = 4.97


def noise_rms_for(sample_rate: float) -> float:
    """Thermal noise per I/Q [counts] at ``sample_rate`` [Hz]: 4.97 counts at 4 Msps, scaled by sqrt(fs)."""
    return NOISE_RMS_AT_4MSPS * math.sqrt(sample_rate / 4e6)


@dataclass(frozen=True)
class Receiver:
    """Receiver impairments (all on by default; see the module docstring for how each was calibrated).

    leakage, leakage_range [m], leakage_dbfs [dBFS, tone amplitude, power mean over channels],
    leakage_spread_db [dB, per-channel log-normal spread];
    floor, floor_dbc [dB relative to the frame's mean clean power per sample], floor_variation [0..1, share
    of the floor's power redrawn each frame];
    dc, dc_counts [counts, modulus per channel];
    iq, iq_gain [Q/I gain - 1], iq_phase_deg [deg off quadrature];
    pattern, az_half_power_deg, el_half_power_deg [deg, one-way -3 dB];
    hpf: the IF high-pass filters (``hpf_response``; corners from the radar configuration);
    seed: the board-fixed random parts (channel phases, leakage levels, the floor's fixed pattern).
    """

    hpf: bool = True
    leakage: bool = True
    leakage_range: float = 0.097
    leakage_dbfs: float = -59.6
    leakage_spread_db: float = 5.8
    floor: bool = True
    floor_dbc: float = -16.7
    floor_variation: float = 0.25
    dc: bool = True
    dc_counts: float = 5.0
    iq: bool = True
    iq_gain: float = 0.015
    iq_phase_deg: float = 0.63
    pattern: bool = True
    az_half_power_deg: float = 60.0
    el_half_power_deg: float = 30.0
    seed: int = 0

    def __post_init__(self):
        if not 0.0 <= self.floor_variation <= 1.0:
            raise ValueError(f"Receiver: floor_variation must be in [0, 1] (got {self.floor_variation})")
        for name in ("az_half_power_deg", "el_half_power_deg"):
            v = getattr(self, name)
            if not 0.0 < v < 90.0:
                raise ValueError(f"Receiver: {name} must be in (0, 90) deg (got {v})")

    def image_db(self) -> float:
        """Image over signal [dB] of this I/Q imbalance (``iq_gain``, ``iq_phase_deg``); -inf when ``iq`` is off."""
        return iq_image_ratio_db(self.iq_gain, math.radians(self.iq_phase_deg)) if self.iq else -math.inf

    def with_image_db(self, level_db: float) -> "Receiver":
        """This receiver with ``iq_gain`` and ``iq_phase_deg`` scaled by one factor so that the image is
        ``level_db`` [dB, < 0]: a board's own calibration, e.g. from ``adcstats.image_level_db`` of one of its
        recordings (the gain-to-phase share of the default stays: one image level does not tell them apart)."""
        if not level_db < 0 or not (self.iq_gain or self.iq_phase_deg):
            raise ValueError(f"Receiver.with_image_db: needs level_db < 0 and a non-zero imbalance (got {level_db})")

        def miss(k: float) -> float:             # the image grows monotonically with the factor k
            return iq_image_ratio_db(k * self.iq_gain, math.radians(k * self.iq_phase_deg)) - level_db

        lo = hi = 1.0
        while miss(hi) < 0:
            hi *= 2
        while miss(lo) > 0:
            lo /= 2
        k = lo if lo == hi else brentq(miss, lo, hi, xtol=1e-12)
        return replace(self, iq=True, iq_gain=k * self.iq_gain, iq_phase_deg=k * self.iq_phase_deg)

    @staticmethod
    def off() -> "Receiver":
        """Every impairment off: the ideal receiver of the analytic checks (symmetric cos^q pattern)."""
        return Receiver(hpf=False, leakage=False, floor=False, dc=False, iq=False, pattern=False)


def hpf_response(freq, radar):
    """Complex response of the IF high-pass chain at beat frequencies ``freq`` [Hz] (float [...], numpy or
    torch): prod over ``radar.hpf1_corner`` and ``hpf2_corner`` of the first-order (j f / fc) / (1 + j f / fc);
    complex128 [...], same library as ``freq``."""
    if isinstance(freq, torch.Tensor):
        f = freq.to(torch.float64)
        h = torch.ones_like(f, dtype=torch.complex128)
        for fc in (radar.hpf1_corner, radar.hpf2_corner):
            s = torch.complex(torch.zeros_like(f), f / fc)
            h = h * s / (1 + s)
        return h
    s = [1j * np.asarray(freq, dtype=np.float64) / fc for fc in (radar.hpf1_corner, radar.hpf2_corner)]
    return (s[0] / (1 + s[0])) * (s[1] / (1 + s[1]))


def _exponent(half_power_deg: float) -> float:
    return math.log(0.5) / math.log(math.cos(math.radians(half_power_deg)))


def pattern_power(directions, receiver: Receiver, g0: float, floor: float) -> torch.Tensor:
    """Power gain of one element towards radar-frame ``directions`` [..., 3] (+x boresight): separable
    G0 cos^qa(az) cos^qe(el), at least ``floor`` (linear)."""
    d = torch.as_tensor(directions)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    rho = torch.sqrt(x * x + y * y)
    cos_az = (x / rho.clamp_min(1e-12)).clamp_min(0)            # 0 behind the board
    cos_el = rho / torch.sqrt(rho * rho + z * z).clamp_min(1e-12)
    g = g0 * cos_az ** _exponent(receiver.az_half_power_deg) * cos_el ** _exponent(receiver.el_half_power_deg)
    return g.clamp_min(floor)


def _board_generator(receiver: Receiver, salt: int) -> torch.Generator:
    return torch.Generator().manual_seed(int(np.random.SeedSequence([receiver.seed, salt]).generate_state(1)[0]))


def _unit_complex_normal(shape, generator) -> torch.Tensor:
    re = torch.randn(shape, generator=generator, dtype=torch.float32)
    im = torch.randn(shape, generator=generator, dtype=torch.float32)
    return torch.complex(re, im) / math.sqrt(2)


def _unit_phases(shape, generator) -> torch.Tensor:
    ang = torch.rand(shape, generator=generator, dtype=torch.float64) * 2 * math.pi
    return torch.polar(torch.ones_like(ang), ang)


class ReceiverModel:
    """The parts of ``Receiver`` for one radar configuration (board-fixed draws and the leakage tone cached per
    frame shape)."""

    def __init__(self, receiver: Receiver, radar, full_scale: float):
        self.rx, self.radar, self.full_scale = receiver, radar, full_scale
        self._cache: dict = {}
        self._shape: dict = {}

    def _floor_shape(self, n: int) -> torch.Tensor:
        """complex64 [n]: H at the n range bins' beat frequencies k fs / n (the complex band holds 0..fs)."""
        if n not in self._shape:
            f = torch.arange(n, dtype=torch.float64) * self.radar.sample_rate / n
            self._shape[n] = hpf_response(f, self.radar).to(torch.complex64)
        return self._shape[n]

    def _board(self, ch_shape, n):
        key = (tuple(ch_shape), n)
        if key not in self._cache:
            r = self.rx
            g = _board_generator(r, 1)
            z = torch.randn(ch_shape, generator=g, dtype=torch.float64)
            lev = 10 ** (r.leakage_spread_db * z / 20)
            lev = lev / torch.sqrt((lev * lev).mean()) if lev.numel() else lev
            leak_amp = (self.full_scale * 10 ** (r.leakage_dbfs / 20)) * lev * _unit_phases(ch_shape, g)
            dc = r.dc_counts * _unit_phases(ch_shape, _board_generator(r, 2))
            floor = _unit_complex_normal(tuple(ch_shape) + (n,), _board_generator(r, 3))
            self._cache[key] = (leak_amp.to(torch.complex64)[..., None] * self._leakage_tone(n),
                                dc.to(torch.complex64), floor)
        return self._cache[key]

    def _leakage_tone(self, n: int) -> torch.Tensor:
        """complex64 [n]: the unit beat of a reflector at ``leakage_range`` over the n samples."""
        tau = 2 * self.rx.leakage_range / C
        rad = self.radar
        nfs = torch.arange(n, dtype=torch.float64) / rad.sample_rate
        cyc = torch.remainder(rad.center_frequency * tau + rad.slope * tau * nfs, 1.0)
        return torch.polar(torch.ones_like(cyc), 2 * math.pi * cyc).to(torch.complex64)

    def _ch_shape(self, x):
        # [loop, tx, rx, sample]: channels (tx, rx); anything else: the dims between the first and the last
        return tuple(x.shape[1:-1]) if x.ndim >= 2 else ()

    def add_analog(self, x: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
        """x complex64 [..., sample] in counts (first axis: loops) -> + leakage + static floor."""
        r = self.rx
        if not (r.leakage or r.floor):
            return x
        ch, n = self._ch_shape(x), x.shape[-1]
        leak, _, base = self._board(ch, n)           # leak: complex64 [*ch, N], built once per frame shape
        power = float((x.real.double() ** 2 + x.imag.double() ** 2).mean()) if x.numel() else 0.0  # the scene's
        if r.leakage:
            x = x + leak
        if r.floor:
            if power > 0:   # the floor follows the scene's power, not the leakage's
                f = base
                if r.floor_variation > 0:
                    fresh = _unit_complex_normal(base.shape, generator)
                    f = math.sqrt(1 - r.floor_variation) * base + math.sqrt(r.floor_variation) * fresh
                if r.hpf:   # the floor enters at the antenna: through the filter, bin by bin
                    f = torch.fft.ifft(torch.fft.fft(f, norm="ortho") * self._floor_shape(n), norm="ortho")
                x = x + math.sqrt(power * 10 ** (r.floor_dbc / 10)) * f
        return x

    def apply(self, x: torch.Tensor, generator: torch.Generator | None, thermal) -> torch.Tensor:
        """The whole chain in counts, before rounding: analog parts, ``thermal(x)`` (adds noise), I/Q, DC."""
        x = self.add_analog(x, generator)
        x = thermal(x)
        r = self.rx
        if r.iq:
            x = iq_imbalance(x, r.iq_gain, math.radians(r.iq_phase_deg))
        if r.dc:
            _, dc, _ = self._board(self._ch_shape(x), x.shape[-1])
            x = x + dc[..., None]
        return x


def iq_imbalance(x: torch.Tensor, gain: float, phase: float) -> torch.Tensor:
    """I' = I, Q' = (1 + gain)(Q cos phase + I sin phase) (phase [rad])."""
    i, q = x.real, x.imag
    q2 = (1 + gain) * (q * math.cos(phase) + i * math.sin(phase))
    return torch.complex(i, q2)
