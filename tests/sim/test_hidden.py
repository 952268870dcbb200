"""Scatter from behind walls (sim.hidden): calibrated against Sionna, and a cabinet behind plasterboard."""

import numpy as np
import pytest
import trimesh

from millipcd.imaging import range_fft
from millipcd.radar import C, IWR6843ISK
from sim.fmcw import DIFFUSE, REFRACTION, SPECULAR, THROUGH_WALL, Synthesizer
from sim.hidden import HiddenScatterers
from sim.slab import normal_incidence, slab_coefficients
from sim.raytrace import RoomTracer, TraceOptions
from millipcd.testing.rooms import METAL, PLASTER, plate_mesh, write_room_folder
from scenes import load as load_room


RADAR = IWR6843ISK.replace(num_loops=2)


def test_slab_coefficients_against_closed_form():
    g, t = normal_incidence("plasterboard", 0.0125, 61.8e9)
    n = np.sqrt(2.73)                                   # ITU plasterboard eps' = 2.73 (loss small)
    assert abs(g) == pytest.approx((n - 1) / (n + 1), rel=0.02)
    # loss: amplitude decays as exp(-alpha d), alpha = sigma / (2 n eps0 c)
    sigma = 0.0085 * 61.8 ** 0.9395
    alpha = sigma / (2 * n * 8.854e-12 * 299_792_458.0)
    assert abs(t) == pytest.approx(np.exp(-alpha * 0.0125) * (1 - g * g).real / 1.0, rel=0.15)
    assert normal_incidence("metal", 0.001, 61.8e9) == (-1 + 0j, 0j)


def test_model_amplitude_matches_sionna_diffuse_on_a_visible_wall(plate_room):
    room = load_room(plate_room(2.5, 0.0, PLASTER))
    tracer = RoomTracer(room, RADAR.center_frequency, TraceOptions(rays=100_000))
    p = tracer.trace((0, 0, 0))
    sionna_power = np.sum(np.abs(p.select((p.kind & DIFFUSE) > 0).a) ** 2)
    model = HiddenScatterers(room, tracer, spacing=0.03, max_points=10 ** 6, max_visible_points=10 ** 6,
                             min_relative_amplitude=0.0)
    everything = model.paths(np.eye(4), include_visible=True)
    hidden = model.paths(np.eye(4))
    visible_power = np.sum(np.abs(everything.a) ** 2) - np.sum(np.abs(hidden.a) ** 2)
    # Known answer: the model's Lambertian sigma uses the 12.5 mm slab's reflection coefficient, as Sionna
    # does (multiple reflections inside the board: |R_slab| = 1.29 |Gamma_half-space| at 62 GHz), so the two
    # agree. Tolerance: Sionna's diffuse sampling (the ratio measured 0.60-0.75 of the slab/half-space
    # factor 1 / 0.616 over seeds 0-3 at 1e5 rays, i.e. 0.97-1.22).
    g_half, _ = normal_incidence("plasterboard", 0.0125, RADAR.center_frequency)
    r_slab = slab_coefficients("plasterboard", 0.0125, RADAR.center_frequency)[0]
    assert abs(g_half) ** 2 / abs(r_slab) ** 2 == pytest.approx(0.616, abs=0.005)
    assert visible_power / sionna_power == pytest.approx(1.0, rel=0.25)
    # what is hidden lies behind the front face (the back and side faces of the 2 cm plate)
    assert len(hidden) > 0 and np.all(hidden.first[:, 0] > 2.5 + 1e-3)


@pytest.fixture(scope="module")
def drywall_rooms(tmp_path_factory):
    """A 0.1 m stud wall (two plasterboard faces) 2 m ahead, with and without a steel cabinet 1 m behind it."""
    base = tmp_path_factory.mktemp("drywall")
    wall = trimesh.creation.box(extents=(0.1, 1.6, 1.6))   # covers the cabinet as seen from the radar
    wall.apply_translation((2.05, 0, 0))
    cabinet = plate_mesh(3.0, 0.0, width=1.0, height=1.8)
    cabinet_mat = {**METAL, "scattering_coefficient": 0.3}
    with_cab = write_room_folder(base / "with", {"wall": (wall, PLASTER), "cabinet": (cabinet, cabinet_mat)})
    without = write_room_folder(base / "without", {"wall": (wall, PLASTER)})
    return load_room(with_cab), load_room(without)


def profile_power(paths):
    prof, ranges = range_fft(Synthesizer(RADAR).clean_frame(paths, np.eye(4)).numpy(), RADAR, pad=2)
    return (np.abs(prof) ** 2).mean(axis=(0, 1, 2)), ranges


def test_cabinet_behind_plasterboard_returns_at_its_range(drywall_rooms):
    with_cab, without = drywall_rooms
    opts = TraceOptions(rays=20_000)
    tr_with = RoomTracer(with_cab, RADAR.center_frequency, opts)
    tr_without = RoomTracer(without, RADAR.center_frequency, opts)
    # Sionna alone (depth 2) sees only the wall: nothing comes back from beyond it
    traced = tr_with.trace((0, 0, 0))
    assert len(traced) > 0 and np.all(traced.last[:, 0] < 2.2) and np.all(traced.first[:, 0] < 2.2)
    hidden_with = HiddenScatterers(with_cab, tr_with).paths(np.eye(4))
    hidden_without = HiddenScatterers(without, tr_without).paths(np.eye(4))
    p_with, ranges = profile_power(hidden_with)
    p_without, _ = profile_power(hidden_without)
    far = ranges > 2.6                                      # beyond the farthest wall point (2.4 m)
    k = np.flatnonzero(far)[np.argmax(p_with[far])]
    assert abs(ranges[k] - 3.0) <= RADAR.range_bin           # the cabinet face, within one range bin
    assert p_without[far].sum() < 0.01 * p_with[far].sum()   # and it is the cabinet that returns there
    # the cabinet's return is attenuated by four plasterboard crossings but well above the noise floor
    syn = Synthesizer(RADAR)
    peak_counts = np.sqrt(p_with[k]) * syn.counts_per_unit
    assert peak_counts > 3 * syn.fe.adc_noise_rms / np.sqrt(RADAR.num_samples)


def _db(x, y):
    return 20 * np.log10(np.abs(x) / np.abs(y))


@pytest.mark.parametrize("material", [PLASTER, METAL])
def test_image_return_matches_sionna_specular_on_a_visible_face(plate_room, material):
    """The analytic image return of a face the radar sees equals Sionna's own specular path."""
    room = load_room(plate_room(2.5, 0.0, material))
    tracer = RoomTracer(room, RADAR.center_frequency, TraceOptions(rays=20_000, diffuse=False))
    traced = tracer.trace((0, 0, 0))
    sionna = traced.select(traced.kind == SPECULAR)
    assert len(sionna) == 1
    model = HiddenScatterers(room, tracer)
    assert len(model.image_paths(np.eye(4))) == (1 if material is PLASTER else 0)   # the plate's back face
    image = model.image_paths(np.eye(4), include_visible=True)
    front = image.select(image.kind == SPECULAR)
    assert len(front) == 1
    assert abs(_db(front.a[0], sionna.a[0])) < 1.0                            # within 1 dB (measured: 0.0)
    assert abs(np.angle(front.a[0] / sionna.a[0])) < 0.1                      # and in phase
    assert front.tau[0] == pytest.approx(sionna.tau[0], rel=1e-6)
    assert front.first_slides.all() and front.last_slides.all()


def test_image_return_through_a_stud_wall_against_closed_form_and_sionna_depth_5(drywall_rooms):
    """A steel face behind a 0.1 m stud wall (two 12.5 mm plasterboard faces): the image return is the
    visible return times T^4 (T per face, ITU-R P.2040 slab; two faces, both ways), the closed form; and it
    equals the path Sionna finds at max_depth 5 (refraction, refraction, reflection, refraction, refraction)."""
    with_cab, _ = drywall_rooms
    f = RADAR.center_frequency
    tracer = RoomTracer(with_cab, f, TraceOptions(rays=20_000, diffuse=False))
    model = HiddenScatterers(with_cab, tracer)
    image = model.image_paths(np.eye(4))
    cab = image.select(np.abs(image.first[:, 0] - 3.0) < 1e-6)
    assert len(cab) == 1 and cab.kind[0] == SPECULAR | REFRACTION | THROUGH_WALL and cab.depth[0] == 5
    # known answer: |a| = |R_metal| sqrt(1 - S^2) |T|^4 lambda / (4 pi 2 d)
    r_metal = slab_coefficients("metal", METAL["thickness_m"], f)[0]
    t = slab_coefficients("plasterboard", PLASTER["thickness_m"], f)[2]
    closed = abs(r_metal) * np.sqrt(1 - 0.3 ** 2) * abs(t) ** 4 * (C / f) / (4 * np.pi * 2 * 3.0)
    assert abs(cab.a[0]) == pytest.approx(closed, rel=1e-4)
    assert 20 * np.log10(abs(t) ** 4) == pytest.approx(-23.1, abs=0.3)       # two faces both ways: -23 dB
    # the same path from Sionna's solver at depth 5 (which the default depth 2 never reaches)
    deep = RoomTracer(with_cab, f, TraceOptions(rays=20_000, diffuse=False, max_depth=5)).trace((0, 0, 0))
    sionna = deep.select((np.abs(deep.last[:, 0] - 3.0) < 1e-3) & (deep.depth == 5))
    assert len(sionna) == 1
    assert abs(_db(cab.a[0], sionna.a[0])) < 1.0 and abs(np.angle(cab.a[0] / sionna.a[0])) < 0.1
    # the wall's own outer face returns through its inner face (depth 3), and nothing is found behind metal
    outer = image.select(np.abs(image.first[:, 0] - 2.1) < 1e-6)
    assert len(outer) == 1 and outer.depth[0] == 3
    assert np.all(image.first[:, 0] <= 3.0 + 1e-6)
