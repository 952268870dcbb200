"""Material presets valid at 60-64 GHz, each mapped to a Sionna RT ITU material (``itu_<name>``).

Where the numbers come from
- ``itu``: the material name in ITU-R P.2040-3, Table 3, as Sionna RT 2.x implements it
  (``sionna/rt/radio_materials/itu.py``). Only materials whose fitted range covers 60-64 GHz are used:
  concrete, plasterboard, ceiling_board, chipboard, metal (1-100 GHz), glass (0.1-100 GHz),
  wood (0.001-100 GHz), floorboard (50-100 GHz). "brick" (1-40 GHz) and "plywood" (1-40 GHz) are NOT
  defined at 60 GHz and are deliberately absent.
- ``itu_abcd``: the P.2040 coefficients, eps_r' = a f^b and sigma = c f^d [S/m] with f in GHz; copied
  from the same table so that the 61.5 GHz values in :func:`permittivity` can be checked without Sionna.
- ``thickness_m``: the slab thickness Sionna uses for transmission through one face. Typical
  construction values: gypsum board 12.5 mm (EN 520 standard board); float glass 6 mm; poured
  concrete partition 0.2 m; chipboard 18 mm and solid-wood 25 mm furniture panels; engineered
  floorboard 15 mm; mineral-fibre ceiling tile 15 mm; sheet steel 1 mm (irrelevant: metal reflects).
  A stud wall is built as a box ~0.1 m deep, so a ray through it crosses two 12.5 mm boards, as in reality.
- ``roughness_m`` sigma (rms surface height) -> ``scattering_coefficient`` S, Sionna's effective-roughness model
  (Degli-Esposti et al., "Measurement and modelling of scattering from buildings", IEEE TAP 55(1), 2007, the
  model Sionna RT implements: the specular field times sqrt(1 - S^2), the rest scattered diffusely).
  Measured relation used: the specular power of a rough surface with Gaussian heights falls by the Rayleigh
  (Kirchhoff) factor rho^2 = exp(-(4 pi sigma cos(theta) / lambda)^2) against a smooth one (Beckmann and
  Spizzichino 1963; measured on smooth and rough walls by Landron, Feuerstein and Rappaport, "In situ
  microwave reflection coefficient measurements for smooth and rough exterior wall surfaces", IEEE VTC 1993).
  Mapping: S^2 = 1 - rho^2 at normal incidence, the one incidence at which a plane returns specularly to a
  monostatic radar (``scattering_from_roughness``; ``tests/sim/test_roughness.py`` checks a rough plate's
  traced specular return against the factor). At 60-64 GHz, indoor materials have been parameterised for
  this model from measurements by Lu et al. (InterDigital, "Propagation characterization of an office building
  in the 60 GHz band", EuCAP 2014: Lambert-law S of painted and unpainted building materials at 60 GHz),
  Pascual-Garcia et al. (IEEE Access 4, 2016: Lambertian and directive parameters of indoor materials at
  60 GHz) and Ju et al. (IEEE ICC 2019: drywall and other indoor surfaces, the directive model confirmed at
  140 GHz). Their common finding is the ordering used here: glass, metal and laminates are nearly specular at
  60 GHz, painted plaster, concrete and acoustic tiles scatter a large share. Their tables were not at hand
  when these values were set: the per-group rms heights ``ROUGHNESS_M`` are ASSUMED typical finishes (float
  glass 1 um; enamel 2 um; painted sheet steel 10 um; melamine 20 um; lacquered floorboard and planed wood
  50 um; painted gypsum 0.15 mm; formed concrete 0.3 mm; upholstery fabric and folds 0.3 mm; fissured
  mineral-fibre tile 0.5 mm), and what they leave open, one common factor on all of them (``ROUGHNESS_SCALE``)
  and the scattering lobe of all (``LOBE``), is FITTED on the grid-scan recording's scene statistics by
  ``benchmarks/calibrate_materials.py`` (docs/simulator_realism.md has the fit and its residuals). The factor
  also absorbs what a wall carries at 5 mm wavelength besides its finish (sockets, frames, seams).
- ``pattern``, ``alpha_r``, ``alpha_i``, ``lambda_``: Sionna's scattering lobe (Degli-Esposti 2007:
  Lambertian, directive around the specular direction, or with a backscattering lobe towards the source);
  ``monostatic_pattern`` evaluates it back towards the radar for ``sim.hidden``'s world-fixed diffuse points.
- ``color``: RGB in [0, 1] for previews only.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from math import comb

import numpy as np

# Sionna RT ITU materials defined at 60 GHz (the contract with sim/).
ITU_60GHZ = ("concrete", "plasterboard", "glass", "wood", "metal", "floorboard", "ceiling_board", "chipboard")

# ITU-R P.2040-3 Table 3 (a, b, c, d) for the band that contains 60 GHz.
ITU_ABCD = {
    "concrete": (5.24, 0.0, 0.0462, 0.7822),
    "plasterboard": (2.73, 0.0, 0.0085, 0.9395),
    "glass": (6.31, 0.0, 0.0036, 1.3394),
    "wood": (1.99, 0.0, 0.0047, 1.0718),
    "metal": (1.0, 0.0, 1e7, 0.0),
    "floorboard": (3.66, 0.0, 0.0044, 1.3515),
    "ceiling_board": (1.48, 0.0, 0.0011, 1.0750),
    "chipboard": (2.58, 0.0, 0.0217, 0.7800),
}


PATTERNS = ("lambertian", "directive", "backscattering")
REFERENCE_FREQUENCY_HZ = 61.5e9      # the middle of the IWR6843's 60-64 GHz band
C0 = 299_792_458.0                   # [m/s]


def rayleigh_factor(roughness_m: float, frequency_hz: float = REFERENCE_FREQUENCY_HZ, cos_theta=1.0):
    """Power factor of a rough surface's specular return against a smooth one's (Kirchhoff, Gaussian
    heights): rho^2 = exp(-(4 pi sigma cos(theta) / lambda)^2), sigma the rms height [m]."""
    g = (4 * np.pi * roughness_m * np.asarray(cos_theta) * frequency_hz / C0) ** 2
    return np.exp(-g)


def scattering_from_roughness(roughness_m: float, frequency_hz: float = REFERENCE_FREQUENCY_HZ) -> float:
    """Sionna's scattering coefficient S for an rms height ``roughness_m`` [m]: its effective-roughness model
    scales the specular field by sqrt(1 - S^2), so S^2 = 1 - rho^2 at normal incidence, the only incidence at
    which a plane returns specularly to a monostatic radar."""
    return float(np.sqrt(1.0 - rayleigh_factor(roughness_m, frequency_hz)))


def monostatic_pattern(cos_theta, pattern: str = "lambertian", alpha_r: int = 1, alpha_i: int = 1,
                       lambda_: float = 1.0) -> np.ndarray:
    """Sionna RT's scattering pattern f_s(k_i, k_o) [1/sr] evaluated back towards the source (k_o = -k_i), at
    incidence cos(theta) (float [M]): the Lambertian cos(theta)/pi, or Degli-Esposti's directive /
    backscattering lobes (``sionna.rt.BackscatteringPattern``: the specular lobe gives cos^(2 alpha_r)(theta)
    back to a monostatic radar, the backscatter lobe 1), normalised over the hemisphere as Sionna does."""
    c = np.clip(np.abs(np.asarray(cos_theta, np.float64)), 0.0, 1.0)
    if pattern == "lambertian":
        return c / np.pi
    lam = 1.0 if pattern == "directive" else float(lambda_)
    a_i = 1 if pattern == "directive" else int(alpha_i)
    w = lam * c ** (2 * int(alpha_r)) + (1 - lam)
    s2 = 1.0 - c * c

    def norm(alpha):      # F_alpha of Degli-Esposti et al. 2007, eq. (14), as Sionna evaluates it
        f, k = np.zeros_like(c), np.zeros_like(c)
        for j in range(alpha + 1):
            if j % 2 == 0:
                i_j = 2 * np.pi / (j + 1)
            else:
                n = (j - 1) // 2
                k = k + s2 ** n * comb(2 * n, n) / 4.0 ** n
                i_j = c * k * 2 * np.pi / (j + 1)
            f = f + i_j * comb(alpha, j)
        return f / 2.0 ** alpha

    return w / (lam * norm(int(alpha_r)) + (1 - lam) * norm(a_i))


@dataclass(frozen=True)
class Material:
    """One material group of a room: what Sionna needs (``itu``, ``thickness_m``, ``scattering_coefficient``,
    the scattering pattern) plus a preview colour and a human description.

    ``roughness_m``: rms surface height [m]; when set, the scattering coefficient at a frequency is
    :func:`scattering_from_roughness` of it (``scattering_at``) and ``scattering_coefficient`` is that value at
    :data:`REFERENCE_FREQUENCY_HZ`; when None (room folders written before roughness was stored),
    ``scattering_coefficient`` is used at every frequency. ``pattern``: one of :data:`PATTERNS`; ``alpha_r``,
    ``alpha_i`` (integers >= 1) and ``lambda_`` (in [0, 1]) are the lobe parameters of Sionna's
    ``DirectivePattern`` (alpha_r) and ``BackscatteringPattern`` (all three)."""

    itu: str
    thickness_m: float
    scattering_coefficient: float
    color: tuple[float, float, float]
    description: str = ""
    roughness_m: float | None = None
    pattern: str = "lambertian"
    alpha_r: int = 1
    alpha_i: int = 1
    lambda_: float = 1.0

    def __post_init__(self):
        if self.itu not in ITU_60GHZ:
            raise ValueError(f"material itu={self.itu!r} is not an ITU material defined at 60 GHz "
                             f"(one of {', '.join(ITU_60GHZ)})")
        if not (self.thickness_m > 0 and 0.0 <= self.scattering_coefficient <= 1.0):
            raise ValueError(f"material {self.itu}: thickness_m must be > 0 and scattering_coefficient in [0, 1]")
        if self.roughness_m is not None and not (0.0 <= self.roughness_m < 0.05):
            raise ValueError(f"material {self.itu}: roughness_m must be in [0, 0.05) m (got {self.roughness_m})")
        if self.pattern not in PATTERNS:
            raise ValueError(f"material {self.itu}: pattern must be one of {', '.join(PATTERNS)} "
                             f"(got {self.pattern!r})")
        if not (int(self.alpha_r) == self.alpha_r >= 1 and int(self.alpha_i) == self.alpha_i >= 1
                and 0.0 <= self.lambda_ <= 1.0):
            raise ValueError(f"material {self.itu}: alpha_r and alpha_i must be integers >= 1 and lambda_ in [0, 1] "
                             f"(got {self.alpha_r}, {self.alpha_i}, {self.lambda_})")

    def scattering_at(self, frequency_hz: float) -> float:
        """The scattering coefficient S at ``frequency_hz`` [Hz]."""
        if self.roughness_m is None:
            return self.scattering_coefficient
        return scattering_from_roughness(self.roughness_m, frequency_hz)

    def pattern_kwargs(self) -> dict:
        """Keyword arguments of Sionna's ``RadioMaterial`` for the scattering pattern."""
        if self.pattern == "directive":
            return {"scattering_pattern": "directive", "alpha_r": int(self.alpha_r)}
        if self.pattern == "backscattering":
            return {"scattering_pattern": "backscattering", "alpha_r": int(self.alpha_r),
                    "alpha_i": int(self.alpha_i), "lambda_": float(self.lambda_)}
        return {"scattering_pattern": "lambertian"}

    def monostatic(self, cos_theta) -> np.ndarray:
        """This material's scattering pattern back towards the source (:func:`monostatic_pattern`) [1/sr]."""
        return monostatic_pattern(cos_theta, self.pattern, self.alpha_r, self.alpha_i, self.lambda_)

    def to_json(self) -> dict:
        d = asdict(self)
        d["color"] = list(self.color)
        return d

    @classmethod
    def from_json(cls, d: dict) -> Material:
        r = d.get("roughness_m")
        return cls(itu=d["itu"], thickness_m=float(d["thickness_m"]),
                   scattering_coefficient=float(d["scattering_coefficient"]),
                   color=tuple(float(c) for c in d.get("color", (0.5, 0.5, 0.5))),
                   description=str(d.get("description", "")), roughness_m=None if r is None else float(r),
                   pattern=str(d.get("pattern", "lambertian")), alpha_r=int(d.get("alpha_r", 1)),
                   alpha_i=int(d.get("alpha_i", 1)), lambda_=float(d.get("lambda_", 1.0)))


def permittivity(itu: str, frequency_hz: float = 61.5e9) -> tuple[float, float]:
    """(relative permittivity eps_r' [1], conductivity sigma [S/m]) of an ITU material at ``frequency_hz``."""
    a, b, c, d = ITU_ABCD[itu]
    f = frequency_hz / 1e9
    return a * f ** b, c * f ** d


# Global parameters the literature leaves open, fitted on the grid recording by benchmarks/calibrate_materials.py
# (the same for every room): a common factor on the rms heights below, and the scattering lobe of every
# rough material ((pattern, alpha_r, alpha_i, lambda_), Sionna's names). Fitted with the world-fixed scatter
# points' incidence-dependent roughness on (``SimConfig.incidence_roughness``): a pure backscattering lobe
# (lambda_ = 0; with the fixed S it was lambda_ = 0.1, the rest of the power then going to grazing floors).
ROUGHNESS_SCALE = 3.0
LOBE = ("backscattering", 1, 20, 0.0)


def rough(itu: str, thickness_m: float, roughness_m: float, color, description: str,
          scale: float = ROUGHNESS_SCALE, lobe=LOBE) -> Material:
    """A material whose scattering coefficient comes from its rms height ``roughness_m`` [m] times ``scale``
    (:func:`scattering_from_roughness` at :data:`REFERENCE_FREQUENCY_HZ`), with the scattering ``lobe``."""
    r = roughness_m * scale
    pattern, alpha_r, alpha_i, lambda_ = lobe
    return Material(itu, thickness_m, round(scattering_from_roughness(r), 6), tuple(color), description,
                    roughness_m=r, pattern=pattern, alpha_r=alpha_r, alpha_i=alpha_i, lambda_=lambda_)


# rms surface heights [m] of each group's finish (the module docstring says where each comes from)
ROUGHNESS_M = {
    "plasterboard_wall": 0.15e-3, "concrete_wall": 0.3e-3, "concrete_floor": 0.3e-3, "concrete_ceiling": 0.3e-3,
    "concrete_pillar": 0.3e-3, "floorboard": 0.05e-3, "ceiling_board": 0.5e-3, "glass": 1e-6, "wood": 0.05e-3,
    "chipboard": 0.02e-3, "metal": 0.01e-3, "whiteboard": 2e-6, "upholstery": 0.3e-3,
}

# (itu, thickness [m], preview colour, description) of each group
_GROUPS = {
    "plasterboard_wall": ("plasterboard", 0.0125, (0.90, 0.88, 0.82), "painted gypsum stud wall"),
    "concrete_wall": ("concrete", 0.20, (0.62, 0.62, 0.60), "poured concrete wall"),
    "concrete_floor": ("concrete", 0.20, (0.50, 0.50, 0.50), "concrete floor slab"),
    "concrete_ceiling": ("concrete", 0.20, (0.75, 0.75, 0.73), "concrete ceiling slab"),
    "concrete_pillar": ("concrete", 0.20, (0.58, 0.58, 0.56), "concrete pillar"),
    "floorboard": ("floorboard", 0.015, (0.66, 0.50, 0.30), "engineered wood floor"),
    "ceiling_board": ("ceiling_board", 0.015, (0.95, 0.95, 0.93), "suspended mineral-fibre tiles"),
    "glass": ("glass", 0.006, (0.55, 0.75, 0.90), "float glass pane"),
    "wood": ("wood", 0.025, (0.55, 0.36, 0.20), "solid wood (doors, tables, frames)"),
    "chipboard": ("chipboard", 0.018, (0.80, 0.70, 0.55), "melamine chipboard furniture"),
    "metal": ("metal", 0.001, (0.35, 0.38, 0.42), "sheet steel (cabinets, frames, radiators)"),
    "whiteboard": ("metal", 0.001, (0.97, 0.97, 0.99), "enamelled steel whiteboard"),
    "upholstery": ("chipboard", 0.018, (0.25, 0.30, 0.45),
                   "fabric over chipboard frame (fabric is nearly transparent at 60 GHz)"),
}


def build_materials(scale: float = ROUGHNESS_SCALE, lobe=LOBE) -> dict[str, Material]:
    """Every material group with its rms height times ``scale`` and the scattering ``lobe``."""
    return {g: rough(itu, t, ROUGHNESS_M[g], color, desc, scale, lobe) for g, (itu, t, color, desc) in _GROUPS.items()}


# Material groups: the key is the group name, used for meshes/GROUP.ply and room.json "materials".
MATERIALS: dict[str, Material] = build_materials()
