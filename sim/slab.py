"""A single-layer slab at the radar's frequency: the permittivity of an ITU material, its half-space and slab
reflection and transmission coefficients (ITU-R P.2040), as Sionna RT evaluates them for its own paths.

``sim.hidden`` uses them for the returns Sionna's default depth leaves out (through-wall image returns, hidden
and world-fixed scatter), so those returns and Sionna's paths share one slab model.
"""

from __future__ import annotations

import numpy as np

from millipcd.radar import C

EPS0 = 8.8541878128e-12  # [F/m]


def permittivity(itu: str, frequency: float) -> complex:
    """Complex relative permittivity eps' - j sigma / (omega eps0) of an ITU material at ``frequency`` [Hz]."""
    from scenes.materials import permittivity as itu_permittivity

    eps_r, sigma = itu_permittivity(itu, frequency)
    return complex(eps_r, -sigma / (2 * np.pi * frequency * EPS0))


def normal_incidence(itu: str, thickness: float, frequency: float) -> tuple[complex, complex]:
    """(Gamma, T): reflection coefficient of the half-space and transmission coefficient of a slab of
    ``thickness`` [m] (phase relative to free space over the same thickness), normal incidence."""
    if itu == "metal":
        return -1.0 + 0j, 0j
    n = np.sqrt(permittivity(itu, frequency))
    if n.imag > 0:
        n = np.conj(n)
    g = (1 - n) / (1 + n)
    k0d = 2 * np.pi * frequency / C * thickness
    e = np.exp(-1j * k0d * n)
    t = (1 - g * g) * e / (1 - g * g * e * e) * np.exp(1j * k0d)
    return complex(g), complex(t)


def slab_coefficients(itu: str, thickness: float, frequency: float, cos_theta: float = 1.0):
    """(r_te, r_tm, t_te, t_tm): reflection and transmission coefficients of a single-layer slab of
    ``thickness`` [m] at incidence cos(theta) (ITU-R P.2040 eqs. (43)-(44); transmission phase not referred to
    free space), evaluated by Sionna RT's own ``itu_coefficients_single_layer_slab`` (float32), so these
    returns and Sionna's paths share one slab model."""
    from sim.device import set_mitsuba_variant

    set_mitsuba_variant()
    import drjit as dr
    import mitsuba as mi
    from sionna.rt.utils import itu_coefficients_single_layer_slab

    eta = permittivity(itu, frequency)
    out = itu_coefficients_single_layer_slab(mi.Float(float(cos_theta)), mi.Complex2f(eta.real, eta.imag),
                                             mi.Float(float(thickness)), mi.Float(C / float(frequency)))
    return tuple(complex(float(dr.real(v)[0]), float(dr.imag(v)[0])) for v in out)
