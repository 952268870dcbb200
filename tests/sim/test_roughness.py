"""A rough plate's specular return against a smooth one's, and the scattering lobe of the world-fixed diffuse
points against Sionna's own diffuse paths."""

import numpy as np
import pytest

from millipcd.radar import IWR6843ISK
from millipcd.testing.rooms import METAL, PLASTER, plate_mesh, write_room_folder
from scenes import load as load_room
from scenes.materials import rayleigh_factor
from sim.fmcw import DIFFUSE, SPECULAR
from sim.hidden import HiddenScatterers
from sim.raytrace import RoomTracer, TraceOptions

RADAR = IWR6843ISK.replace(num_loops=2)


def plate(tmp_path, name, material):
    return load_room(write_room_folder(tmp_path / name, {"plate": (plate_mesh(2.5, 0.0), material)}))


@pytest.mark.parametrize("sigma", [0.2e-3, 0.4e-3])
def test_rough_plate_specular_return_falls_by_the_rayleigh_factor(tmp_path, sigma):
    """Known answer (Kirchhoff, Gaussian heights): at normal incidence the specular power of a plate of rms
    height sigma is exp(-(4 pi sigma / lambda)^2) times the smooth plate's (-1.1 dB at 0.2 mm, -4.6 dB at
    0.4 mm at 61 GHz), both in Sionna's traced path and in the image return of sim.hidden."""
    f = RADAR.center_frequency
    expected_db = 10 * np.log10(rayleigh_factor(sigma, f))
    got = {}
    for name, rough in (("smooth", 0.0), ("rough", sigma)):
        room = plate(tmp_path, name, {**METAL, "roughness_m": rough})
        tracer = RoomTracer(room, f, TraceOptions(rays=20_000, diffuse=False))
        traced = tracer.trace((0, 0, 0))
        spec = traced.select(traced.kind == SPECULAR)
        assert len(spec) == 1
        image = HiddenScatterers(room, tracer).image_paths(np.eye(4), include_visible=True)
        got[name] = (abs(spec.a[0]) ** 2, abs(image.select(image.kind == SPECULAR).a[0]) ** 2)
    for k in range(2):
        ratio_db = 10 * np.log10(got["rough"][k] / got["smooth"][k])
        assert ratio_db == pytest.approx(expected_db, abs=0.5)
    assert expected_db < -1.0


@pytest.mark.parametrize("lobe", [{"pattern": "lambertian"},
                                  {"pattern": "backscattering", "alpha_r": 1, "alpha_i": 20, "lambda_": 0.1}])
def test_fixed_diffuse_follows_the_material_lobe_as_sionna(tmp_path, lobe):
    """The world-fixed diffuse points of sim.hidden scale with the material's lobe back towards the radar as
    Sionna's diffuse paths do: the plate turned 40 degrees, where this backscattering lobe returns 4x the
    Lambertian power (a model that ignored the lobe would be off by that)."""
    mat = {**PLASTER, "roughness_m": 0.3e-3, **lobe}
    d = tmp_path / lobe["pattern"]
    room = load_room(write_room_folder(d, {"plate": (plate_mesh(2.5, 40.0), mat)}))
    tracer = RoomTracer(room, RADAR.center_frequency, TraceOptions(rays=100_000))
    p = tracer.trace((0, 0, 0))
    sionna_power = np.sum(np.abs(p.select((p.kind & DIFFUSE) > 0).a) ** 2)
    model = HiddenScatterers(room, tracer, spacing=0.03, max_points=10 ** 6, max_visible_points=10 ** 6,
                             min_relative_amplitude=0.0)
    visible = np.sum(np.abs(model.paths(np.eye(4), include_visible=True).a) ** 2) \
        - np.sum(np.abs(model.paths(np.eye(4)).a) ** 2)
    # tolerance as the Lambertian check at normal incidence in test_hidden.py (Sionna's diffuse sampling)
    assert visible / sionna_power == pytest.approx(1.0, rel=0.3)
