"""A multi-part office chair against a flat metal plate of its size, both 2 m from the radar (Sionna RT).

Known answers: the plate returns its mirror image, |a| = |Gamma| lambda / (4 pi 2R) (test_raytrace.py);
the chair has no flat metal and no large face towards a radar at the heights of a scan (0.3-0.8 m), so its
strongest path is at least 20 dB below the plate's there. Above that, on the normal of the reclined
backrest, its strongest specular path is the mirror return of the central slat, weighted by the slab reflection
coefficient of the upholstery group and its roughness (sqrt(1 - S^2)): that material sets the mirror return.
"""

import dataclasses

import numpy as np
import pytest

from millipcd.radar import IWR6843ISK, C
from scenes import furniture as F
from scenes.geometry import Obj, Part
from scenes.materials import MATERIALS
from scenes.room import Room
from sim.slab import slab_coefficients
from sim.fmcw import SPECULAR
from sim.raytrace import RoomTracer, TraceOptions

F0 = IWR6843ISK.center_frequency
LAM = C / F0
R = 2.0
POLY = np.array([[-1, -2], [3.5, -2], [3.5, 2], [-1, 2]], float)
SCAN = [(0.0, 0.3), (0.0, 0.43), (0.0, 0.65), (0.3, 0.8), (-0.3, 0.5)]   # (y, z) of the radar [m]; 0.43: the mechanism


@pytest.fixture(scope="module")
def chair():
    return F.office_chair("chair", R, 0.0, np.pi / 2)      # its front (+y) towards the radar at x = 0


@pytest.fixture(scope="module")
def t_chair(chair):
    return RoomTracer(Room("chair", POLY, 2.5, [], [chair]), F0, TraceOptions())


def strongest(tracer, y, z):
    p = tracer.trace((0.0, y, z))
    if len(p.a) == 0:
        return 0.0, p, -1
    k = int(np.argmax(np.abs(p.a)))
    return float(np.abs(p.a[k])), p, k


def test_chair_is_20_db_below_a_metal_plate_of_its_size(chair, t_chair):
    lo, hi = chair.bounds()
    size = (0.02, hi[1] - lo[1], hi[2] - lo[2])
    plate = Obj("plate", "plate", [Part("metal", (R + 0.01, 0.0, (lo[2] + hi[2]) / 2), size)])
    t_plate = RoomTracer(Room("plate", POLY, 2.5, [], [plate]), F0, TraceOptions())
    mirror = LAM / (4 * np.pi * 2 * R)
    a_plate, _, _ = strongest(t_plate, 0.0, 0.65)
    assert 20 * np.log10(a_plate / mirror) == pytest.approx(0.0, abs=0.1)
    found = [strongest(t_chair, y, z)[0] for y, z in SCAN]
    assert sum(a > 0 for a in found) >= 3                 # the chair is seen
    worst = max(found)
    print(f"plate {20 * np.log10(a_plate):.1f} dB, chair {20 * np.log10(worst):.1f} dB (strongest path |a|)")
    assert 20 * np.log10(worst / a_plate) <= -20.0


def test_on_the_backrest_normal_the_upholstery_sets_the_level(chair):
    # Specular paths only, and the upholstery at 0.3 mm rms (S = 0.67, -2.6 dB): at the preset's roughness (S ~ 1)
    # Sionna samples so few specular reflections on it that the slat's mirror path is not found at 2e4 rays
    room = Room("chair", POLY, 2.5, [], [chair])
    m = dataclasses.replace(MATERIALS["upholstery"], roughness_m=0.3e-3)
    room.materials["upholstery"] = m
    p = RoomTracer(room, F0, TraceOptions(diffuse=False)).trace((0.0, 0.0, 1.0))
    spec = np.flatnonzero(p.kind == SPECULAR)
    k = int(spec[np.argmax(np.abs(p.a[spec]))])
    a = float(np.abs(p.a[k]))
    # the slab reflection, reduced by the upholstery's roughness as Sionna's effective-roughness model does
    gamma = abs(slab_coefficients(m.itu, m.thickness_m, F0, 1.0)[0]) * np.sqrt(1 - m.scattering_at(F0) ** 2)
    expected = gamma * LAM / (4 * np.pi * p.tau[k] * C)
    assert p.depth[k] == 1 and 20 * np.log10(a / expected) == pytest.approx(0.0, abs=0.5)
    assert abs(p.tau[k] * C / 2 - (R + 0.26)) < 0.05        # the backrest, 0.24-0.28 m behind the chair's centre
