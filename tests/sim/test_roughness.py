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


@pytest.mark.parametrize("yaw", [0.0, 60.0])
def test_incidence_roughness_scales_each_point_by_its_rayleigh_share(tmp_path, yaw):
    """With ``incidence_roughness`` a world-fixed scatter point of rms height sigma seen at incidence theta
    returns (1 - exp(-(4 pi sigma cos(theta) / lambda)^2)) / S^2 of its power with the material's fixed S
    (S^2 = 1 - exp(-(4 pi sigma / lambda)^2)): the same at normal incidence, 0.31 of it at 60 degrees for
    sigma = 0.3 mm at 62 GHz (a model that kept S would give 1)."""
    sigma = 0.3e-3
    mat = {**PLASTER, "roughness_m": sigma}
    room = load_room(write_room_folder(tmp_path / f"p{yaw:g}", {"plate": (plate_mesh(2.5, yaw, 0.4, 0.4), mat)}))
    tracer = RoomTracer(room, RADAR.center_frequency, TraceOptions(rays=1000))
    kw = dict(spacing=0.02, max_points=10 ** 6, max_visible_points=10 ** 6, min_relative_amplitude=0.0)
    fixed = HiddenScatterers(room, tracer, **kw).paths(np.eye(4), include_visible=True)
    varying = HiddenScatterers(room, tracer, incidence_roughness=True, **kw).paths(np.eye(4), include_visible=True)
    assert np.array_equal(fixed.first, varying.first)        # the same points (seed), only the power differs
    # the front face's points: within 1 mm of its plane and 1 cm inside its edges (the side faces meet it
    # there), the plate turned by yaw about (2.5, 0, 0)
    n = np.array([-np.cos(np.radians(yaw)), -np.sin(np.radians(yaw)), 0.0])
    t = np.array([-n[1], n[0], 0.0])
    q = fixed.first - [2.5, 0, 0]
    front = (np.abs(q @ n) < 1e-3) & (np.abs(q @ t) < 0.19) & (np.abs(q[:, 2]) < 0.19)
    assert front.sum() > 100
    p = fixed.first[front]
    cos = np.abs(p @ n) / np.linalg.norm(p, axis=1)
    lam = 299_792_458.0 / RADAR.center_frequency
    s2 = 1 - np.exp(-(4 * np.pi * sigma / lam) ** 2)
    expected = (1 - np.exp(-(4 * np.pi * sigma * cos / lam) ** 2)) / s2
    ratio = np.abs(varying.a[front]) ** 2 / np.abs(fixed.a[front]) ** 2
    np.testing.assert_allclose(ratio, expected, rtol=1e-3)
    if yaw == 60.0:
        assert np.median(ratio) == pytest.approx(0.31, abs=0.03)
    else:
        assert np.median(ratio) == pytest.approx(1.0, abs=0.01)
