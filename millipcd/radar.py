"""FMCW radar configuration: chirp parameters and antenna layout (numpy only).

Frames and units (docs/ARCHITECTURE.md): SI units; radar frame +x boresight, +y left, +z up.

A frame is ``num_loops`` repetitions of one chirp per TX in ``tx_order`` (TDM MIMO), so the ADC data of
one frame is ``complex64 [loop, tx, rx, sample]`` with ``tx`` indexing ``tx_order`` slots.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field

import numpy as np

C = 299_792_458.0  # speed of light [m/s]


@dataclass(frozen=True)
class RadarConfig:
    """Chirp and antenna parameters of a TDM-MIMO FMCW radar.

    Attributes:
        start_frequency: carrier at the start of the ramp [Hz].
        slope: frequency slope [Hz/s].
        sample_rate: complex ADC sample rate [Hz].
        num_samples: ADC samples per chirp.
        num_loops: chirp loops per frame (each loop fires every TX of ``tx_order`` once).
        idle_time: idle time before each ramp [s].
        adc_start_time: time from ramp start to the first ADC sample [s].
        ramp_end_time: ramp duration [s].
        frame_period: time between frame starts [s].
        tx_order: TX index fired in each TDM slot of a loop, e.g. (0, 1, 2).
        tx_positions: float64 [n_tx, 3] TX phase centres in the radar frame [m].
        rx_positions: float64 [n_rx, 3] RX phase centres in the radar frame [m].
        name: free-text label.
        hpf1_corner, hpf2_corner: corners of the receiver's two IF high-pass filters [Hz] (TI's profileCfg
            hpfCornerFreq1 and hpfCornerFreq2; defaults 175 kHz and 350 kHz, codes 0 0, as the ISK's
            configurations set them). ``sim.receiver.hpf_response`` is their response.
    """

    start_frequency: float
    slope: float
    sample_rate: float
    num_samples: int
    num_loops: int
    idle_time: float
    adc_start_time: float
    ramp_end_time: float
    frame_period: float
    tx_order: tuple[int, ...]
    tx_positions: np.ndarray = field(repr=False)
    rx_positions: np.ndarray = field(repr=False)
    name: str = ""
    hpf1_corner: float = 175e3
    hpf2_corner: float = 350e3

    def __post_init__(self):
        tx = np.asarray(self.tx_positions, dtype=np.float64).reshape(-1, 3)
        rx = np.asarray(self.rx_positions, dtype=np.float64).reshape(-1, 3)
        object.__setattr__(self, "tx_positions", tx)
        object.__setattr__(self, "rx_positions", rx)
        object.__setattr__(self, "tx_order", tuple(int(i) for i in self.tx_order))
        object.__setattr__(self, "num_samples", int(self.num_samples))
        object.__setattr__(self, "num_loops", int(self.num_loops))
        problems = []
        for name in ("start_frequency", "slope", "sample_rate", "frame_period", "ramp_end_time", "hpf1_corner",
                     "hpf2_corner"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                problems.append(f"{name} must be > 0 (got {v})")
        if self.num_samples < 2 or self.num_loops < 1:
            problems.append(f"num_samples >= 2 and num_loops >= 1 required (got {self.num_samples}, {self.num_loops})")
        if not self.tx_order or any(i < 0 or i >= len(tx) for i in self.tx_order):
            problems.append(f"tx_order {self.tx_order} must index the {len(tx)} TX positions")
        if len(rx) < 1 or not np.all(np.isfinite(tx)) or not np.all(np.isfinite(rx)):
            problems.append("antenna positions must be finite, with at least one RX")
        if self.adc_start_time + self.num_samples / max(self.sample_rate, 1e-30) > self.ramp_end_time * (1 + 1e-9):
            problems.append(
                f"sampling ({self.adc_start_time * 1e6:.2f} us + {self.num_samples} samples at "
                f"{self.sample_rate / 1e6:.3f} Msps) ends after the ramp ({self.ramp_end_time * 1e6:.2f} us)")
        if self.chirp_period * self.chirps_per_frame > self.frame_period * (1 + 1e-9):
            problems.append(f"{self.chirps_per_frame} chirps of {self.chirp_period * 1e6:.1f} us do not fit "
                            f"in the frame period {self.frame_period * 1e3:.2f} ms")
        if problems:
            raise ValueError("invalid RadarConfig: " + "; ".join(problems))

    # ---- sizes -----------------------------------------------------------------------------------
    @property
    def num_tx(self) -> int:
        """TDM slots per loop (= len(tx_order)); the ``tx`` axis of ADC data."""
        return len(self.tx_order)

    @property
    def num_rx(self) -> int:
        return len(self.rx_positions)

    @property
    def num_virtual(self) -> int:
        return self.num_tx * self.num_rx

    @property
    def frame_shape(self) -> tuple[int, int, int, int]:
        """Shape of one frame of ADC data: (loop, tx, rx, sample)."""
        return (self.num_loops, self.num_tx, self.num_rx, self.num_samples)

    @property
    def chirps_per_frame(self) -> int:
        return self.num_loops * self.num_tx

    # ---- timing and frequency ---------------------------------------------------------------------
    @property
    def chirp_period(self) -> float:
        """Time from one chirp start to the next [s]."""
        return self.idle_time + self.ramp_end_time

    @property
    def frame_rate(self) -> float:
        return 1.0 / self.frame_period

    @property
    def ramp_bandwidth(self) -> float:
        """Frequency swept by the whole ramp [Hz]."""
        return self.slope * self.ramp_end_time

    @property
    def bandwidth(self) -> float:
        """Frequency swept while the ADC samples [Hz]; sets the range resolution."""
        return self.slope * self.num_samples / self.sample_rate

    @property
    def sampling_start_frequency(self) -> float:
        """Carrier at the first ADC sample [Hz]."""
        return self.start_frequency + self.slope * self.adc_start_time

    @property
    def center_frequency(self) -> float:
        """Carrier at the centre of the sampled sweep [Hz] (sample index (N-1)/2)."""
        return self.sampling_start_frequency + self.slope * (self.num_samples - 1) / (2 * self.sample_rate)

    @property
    def wavelength(self) -> float:
        """Wavelength at ``center_frequency`` [m]; the phase reference of backprojection."""
        return C / self.center_frequency

    @property
    def range_resolution(self) -> float:
        """c / (2 B) with B the sampled bandwidth [m]."""
        return C / (2 * self.bandwidth)

    @property
    def range_bin(self) -> float:
        """Range per FFT bin of an unpadded range FFT: c fs / (2 S N) [m] (= range_resolution)."""
        return C * self.sample_rate / (2 * self.slope * self.num_samples)

    @property
    def max_range(self) -> float:
        """Largest unambiguous range with complex sampling: c fs / (2 S) [m]."""
        return C * self.sample_rate / (2 * self.slope)

    @property
    def max_velocity(self) -> float:
        """Largest unambiguous radial velocity: lambda / (4 T_loop) [m/s], T_loop = n_tx chirp periods."""
        return self.wavelength / (4 * self.chirp_period * self.num_tx)

    @property
    def velocity_resolution(self) -> float:
        """Radial velocity per Doppler bin of a frame's loops: lambda / (2 L T_loop) = 2 max_velocity / L [m/s]."""
        return 2 * self.max_velocity / self.num_loops

    # ---- antennas ---------------------------------------------------------------------------------
    @property
    def virtual_positions(self) -> np.ndarray:
        """float64 [n_tx*n_rx, 3]: monostatic-equivalent phase centres (tx_i + rx_j)/2 [m].

        Index i*n_rx + j, with i the TDM slot (``tx_order[i]``) and j the RX.
        """
        tx = self.tx_positions[list(self.tx_order)]
        return ((tx[:, None, :] + self.rx_positions[None, :, :]) / 2).reshape(-1, 3)

    def beat_frequency(self, distance):
        """Beat frequency of a reflector at one-way distance ``distance`` [m]: 2 R S / c [Hz]."""
        return 2 * np.asarray(distance) * self.slope / C

    def chirp_start_times(self) -> np.ndarray:
        """float64 [loop, tx]: start time of each chirp relative to the frame start [s]."""
        k = np.arange(self.chirps_per_frame).reshape(self.num_loops, self.num_tx)
        return k * self.chirp_period

    # ---- (de)serialisation -----------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["tx_positions"] = self.tx_positions.tolist()
        d["rx_positions"] = self.rx_positions.tolist()
        d["tx_order"] = list(self.tx_order)
        return d

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), **kw)

    @classmethod
    def from_dict(cls, d: dict) -> "RadarConfig":
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        missing = {f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING
                   and f.default_factory is dataclasses.MISSING} - set(d)
        if unknown or missing:
            raise ValueError(f"RadarConfig JSON: unknown fields {sorted(unknown)}, missing fields {sorted(missing)}")
        return cls(**d)

    @classmethod
    def from_json(cls, text: str) -> "RadarConfig":
        return cls.from_dict(json.loads(text))

    def replace(self, **changes) -> "RadarConfig":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def __eq__(self, other):
        if not isinstance(other, RadarConfig):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __hash__(self):
        return hash(self.to_json(sort_keys=True))


def _iwr6843isk() -> RadarConfig:
    # Antenna layout (docs/ARCHITECTURE.md), in half-wavelengths at the design frequency 62 GHz (centre of 60-64 GHz):
    # (azimuth, elevation) RX j at (j, 0); TX1 (0, 0), TX2 (2, 1), TX3 (4, 0). Azimuth index grows towards
    # -y (to the right, as TI's x axis), elevation towards +z. The sign of the azimuth axis on the real board
    # is not verified by a capture (see the shared DCA1000 README); it only mirrors images left/right.
    half = C / 62e9 / 2
    rx = [(0.0, -j * half, 0.0) for j in range(4)]
    tx = [(0.0, 0.0, 0.0), (0.0, -2 * half, half), (0.0, -4 * half, 0.0)]
    return RadarConfig(
        # A 4 GHz ramp from 60 GHz: 100 MHz/us for 40 us; 256 complex samples at 7.2 Msps from 3 us
        # (3.56 GHz sampled: 4.2 cm range resolution, 10.8 m maximum range); 16 loops; 50 frames/s.
        start_frequency=60e9, slope=100e12, sample_rate=7.2e6, num_samples=256, num_loops=16,
        idle_time=7e-6, adc_start_time=3e-6, ramp_end_time=40e-6, frame_period=20e-3,
        tx_order=(0, 1, 2), tx_positions=np.array(tx), rx_positions=np.array(rx), name="IWR6843ISK",
    )


IWR6843ISK: RadarConfig = _iwr6843isk()
"""The TI IWR6843ISK (3 TX x 4 RX, 60-64 GHz) with a 50 frames/s indoor profile."""

FIELD_OF_VIEW_DEG = (60.0, 30.0)
"""Half-angles (azimuth, elevation) [deg] of the IWR6843ISK's useful field of view."""


def spherical(points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(range [m], azimuth [deg], elevation [deg]) of radar-frame ``points`` float [..., 3] (+x boresight, +y
    left, +z up): azimuth atan2(y, x), elevation arcsin(z / r), as :func:`in_field_of_view` measures them."""
    p = np.asarray(points)
    r = np.linalg.norm(p, axis=-1)
    return (r, np.degrees(np.arctan2(p[..., 1], p[..., 0])),
            np.degrees(np.arcsin(np.clip(p[..., 2] / np.maximum(r, 1e-9), -1, 1))))


def in_field_of_view(points: np.ndarray, world_T_radar: np.ndarray, fov=FIELD_OF_VIEW_DEG,
                     max_range: float = 10.0) -> np.ndarray:
    """bool [M]: ``points [M, 3]`` (world [m]) within +-fov[0] deg azimuth, +-fov[1] deg elevation and
    ``max_range`` [m] of a radar at ``world_T_radar [4, 4]`` (radar frame: +x boresight, +y left, +z up).

    The one field-of-view test of the project (simulated ground truth in ``scenes.visibility``, the real
    importer's ground truth in ``hardware.importer``). In the radar frame (x, y, z): azimuth
    atan2(y, x), elevation atan2(z, hypot(x, y)) -- the angle above the radar's horizontal plane, as
    ``arcsin(z / r)``; a point behind the radar (x <= 0) is outside any field of view narrower than 90 deg.
    Computed in the points' dtype (float32 points stay float32).
    """
    R, t = world_T_radar[:3, :3], world_T_radar[:3, 3]
    # radar-frame coordinates q = R^T (p - t), column by column: (N,3)@(3,3) matmul is ~5x slower here
    d = [points[:, i] - points.dtype.type(t[i]) for i in range(3)]
    x, y, z = (d[0] * R[0, k].astype(points.dtype) + d[1] * R[1, k].astype(points.dtype)
               + d[2] * R[2, k].astype(points.dtype) for k in range(3))
    # angle tests without trigonometry: |az| <= a  <=>  |y| <= x tan(a) (x > 0, a < 90 deg), and
    # |el| <= e  <=>  z^2 <= tan(e)^2 (x^2 + y^2)
    tan_az, tan_el = np.tan(np.deg2rad(fov[0])), np.tan(np.deg2rad(fov[1]))
    if fov[0] < 90:
        ok = (x > 0) & (np.abs(y) <= x * tan_az)
    else:  # a half-angle of 90 deg or more: compare the angle itself
        ok = np.abs(np.arctan2(y, x)) <= np.deg2rad(fov[0])
    h2 = x * x + y * y
    r2 = h2 + z * z
    ok &= (z * z <= tan_el * tan_el * h2) & (r2 <= max_range * max_range) & (r2 > 1e-12)
    return ok
