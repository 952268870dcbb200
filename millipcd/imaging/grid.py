"""The imaging configuration and the local polar voxel grid in the radar frame.

Default grid, for the IWR6843ISK preset (documented in docs/imaging.md):

- range 0.3 m .. min(0.95 max_range, 10 m) in steps of the range resolution c/2B (4.2 cm): the first
  0.3 m hold the TX-RX leakage and the hand holding the radar;
- azimuth -60..60 deg in 4 deg steps: the 8-element (lambda/2) azimuth aperture resolves 2/8 rad = 14.3 deg
  at boresight, so 4 deg samples it 3.6x finer than its resolution;
- elevation -30..30 deg in 7.5 deg steps: the virtual array has only two rows (TX2 raised by lambda/2),
  a 57 deg resolution, so 7.5 deg is 7.6x finer; +-30 deg is about the ISK antenna's elevation beam.

That is 232 x 31 x 9 = 64,728 voxels for each of the 12 virtual channels.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass

import numpy as np

from millipcd.radar import RadarConfig


@dataclass(frozen=True)
class ImagingConfig:
    """Parameters of the Reflection Points Generator (all angles in degrees, distances in metres).

    Detection (per frame): a voxel becomes a point when
      1. its SNR, |I| over the noise that the same backprojection gives from the frame's noise floor
         (median range-profile magnitude), is at least ``snr_db`` (a CFAR-like rule: the false-alarm
         rate per voxel is exp(-10^(snr_db/10)) for Gaussian noise, 1e-7 at 12 dB, whatever the
         amplitude weighting or range); and
      2. it is within ``dynamic_range_db`` of the frame's strongest voxel, which removes the sidelobes
         (about -24 dB with the default Hann taper across the array) of strong reflectors that rule 1 keeps; and
      3. with ``peaks``, it is the local maximum of its 3x3x3 neighbourhood (range, azimuth, elevation),
         so one reflector gives one point instead of its whole main lobe (57 deg tall in elevation).

    ``amplitude`` sets the per-voxel weight of Algorithm 1: "paper" is the paper's 1/(4 pi d^2), which on
    top of the 1/d^2 fall-off of the echo makes far voxels ~d^4 weaker and, with rule 2, removes them;
    "compensated" (default) multiplies by (d / 1 m)^2 instead, so intensity tracks reflectivity and rule 2
    compares reflectors, not distances; "none" applies no weight. Rule 1 is unaffected by this choice.
    """

    r_min: float = 0.3
    r_max: float | None = None          # None: min(0.95 * radar.max_range, 10 m)
    dr: float | None = None             # None: radar.range_resolution
    az_limits: tuple[float, float] = (-60.0, 60.0)
    az_step: float = 4.0
    el_limits: tuple[float, float] = (-30.0, 30.0)
    el_step: float = 7.5
    window: str = "hann"
    array_taper: str = "hann"           # Hann over the aperture's y, z extents ("hann" | "none"; bpcore.hann_taper)
    pad: int = 4                        # range-FFT zero padding before linear interpolation
    loops: str = "mean"                 # "mean": coherent mean over the loops of a frame; "first": loop 0
    amplitude: str = "compensated"      # "compensated" | "paper" | "none"
    snr_db: float = 12.0
    dynamic_range_db: float = 20.0
    peaks: bool = True
    chunk_frames: int = 32
    # world mode: each frame's SNR image is accumulated (non-coherently) in world voxels of this size
    world_voxel: float = 0.08
    world_snr_db: float = 6.0           # threshold on the mean SNR over the frames that observed a voxel
    world_min_hits: int = 3             # at least this many frame-voxels above snr_db must land in a voxel

    def __post_init__(self):
        if self.amplitude not in ("compensated", "paper", "none"):
            raise ValueError(f"amplitude must be compensated, paper or none (got {self.amplitude!r})")
        if self.loops not in ("mean", "first"):
            raise ValueError(f"loops must be mean or first (got {self.loops!r})")
        if self.array_taper not in ("hann", "none"):
            raise ValueError(f"array_taper must be hann or none (got {self.array_taper!r})")
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name.endswith("_limits"):
                if (len(v) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
                        or not v[0] < v[1]):
                    raise ValueError(f"{f.name} must be two increasing numbers [deg], got {list(v)}")
            elif f.type in ("float", "float | None", "int"):
                if v is None and "None" in f.type:
                    continue
                if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                    raise ValueError(f"{f.name} must be a number, got {v!r}")
        for name in ("az_step", "el_step", "world_voxel", "r_min"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.dr is not None and not self.dr > 0:
            raise ValueError(f"dr must be > 0, got {self.dr}")
        if self.pad < 1 or self.chunk_frames < 1:
            raise ValueError("pad and chunk_frames must be >= 1")

    def to_dict(self):
        return dataclasses.asdict(self)

    def to_json(self, **kw):
        return json.dumps(self.to_dict(), **kw)

    @classmethod
    def from_dict(cls, d):
        d = dict(d)
        for k in ("az_limits", "el_limits"):
            if k in d:
                d[k] = tuple(d[k])
        return cls(**d)

    def replace(self, **kw) -> "ImagingConfig":
        return dataclasses.replace(self, **kw)


@dataclass(frozen=True)
class PolarGrid:
    """Voxel centres on a (range, azimuth, elevation) grid in the radar frame.

    ranges [Nr] [m], azimuths [Na] [rad] (positive towards +y, left), elevations [Ne] [rad] (positive up).
    """

    ranges: np.ndarray
    azimuths: np.ndarray
    elevations: np.ndarray

    @classmethod
    def from_config(cls, radar: RadarConfig, cfg: ImagingConfig) -> "PolarGrid":
        r_max = cfg.r_max if cfg.r_max is not None else min(0.95 * radar.max_range, 10.0)
        dr = cfg.dr if cfg.dr is not None else radar.range_resolution
        if not 0 < cfg.r_min < r_max <= radar.max_range:
            raise ValueError(f"imaging range {cfg.r_min}..{r_max} m must lie inside 0..{radar.max_range:.2f} m")
        ranges = np.arange(cfg.r_min, r_max + 1e-9, dr)
        az = np.deg2rad(_steps(cfg.az_limits, cfg.az_step))
        el = np.deg2rad(_steps(cfg.el_limits, cfg.el_step))
        return cls(ranges, az, el)

    @property
    def shape(self) -> tuple[int, int, int]:
        return (len(self.ranges), len(self.azimuths), len(self.elevations))

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def directions(self) -> np.ndarray:
        """float64 [Na, Ne, 3] unit vectors (cos e cos a, cos e sin a, sin e)."""
        a, e = np.meshgrid(self.azimuths, self.elevations, indexing="ij")
        return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1)

    def points(self) -> np.ndarray:
        """float64 [Nr, Na, Ne, 3] voxel centres in the radar frame [m]."""
        return self.ranges[:, None, None, None] * self.directions()[None]


def _steps(limits, step):
    lo, hi = limits
    n = int(np.floor((hi - lo) / step + 1e-9)) + 1
    return lo + step * np.arange(n)
