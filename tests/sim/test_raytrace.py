"""Ray-traced returns (Sionna RT) through the FMCW synthesis, against geometry."""

import numpy as np
import pytest

from millipcd.imaging import range_fft
from millipcd.radar import C, IWR6843ISK
from sim.fmcw import DIFFUSE, ReturnPaths, Synthesizer
from sim.raytrace import RoomTracer, TraceOptions
from millipcd.testing.rooms import PLASTER
from scenes import load as load_room


RADAR = IWR6843ISK.replace(num_loops=2)
SPECULAR_ONLY = TraceOptions(rays=20_000, diffuse=False)


def pose(x=0.0, y=0.0, z=0.0):
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def peak(clean, pad=4):
    prof, ranges = range_fft(clean, RADAR, pad=pad)
    k = int(np.argmax(np.abs(prof[0, 0, 0])))
    return prof, ranges, k


@pytest.mark.parametrize("R", [1.0, 2.5, 4.0])
def test_plate_range_peak(plate_room, R):
    paths = RoomTracer(load_room(plate_room(R)), RADAR.center_frequency, SPECULAR_ONLY).trace((0, 0, 0))
    assert len(paths) >= 1
    adc = Synthesizer(RADAR).frame(paths, pose(), noise=True)
    prof, ranges = range_fft(adc, RADAR, pad=1)
    k = int(np.argmax(np.abs(prof[0, 0, 0])))
    assert abs(k - RADAR.beat_frequency(R) / RADAR.sample_rate * RADAR.num_samples) <= 1.0


@pytest.mark.parametrize("R", [1.0, 2.5, 4.0])
def test_metal_plate_returns_the_radar_equation_power(plate_room, R):
    """Sionna's one-bounce return from a 2 x 1 m metal plate at normal incidence, against the radar equation
    Pr/Pt = G^2 lambda^2 sigma / ((4 pi)^3 R^4) with isotropic antennas (G = 1). The plate sits deep in its
    near field (far field beyond 2 D^2 / lambda = 1.6 km), where physical optics integrates to the mirror
    image: sigma = pi R^2 |Gamma|^2, i.e. |a|^2 = |Gamma|^2 (lambda / (4 pi 2R))^2. (The far-field PO RCS
    4 pi A^2 / lambda^2 applies to a plate smaller than a Fresnel zone, sqrt(lambda R) ~ 11 cm here,
    which ray tracing does not resolve: it returns the mirror answer for any plate holding the specular
    point.) Gamma: the normal-incidence reflection coefficient of ITU metal (sigma = 1e7 S/m)."""
    from scenes.materials import permittivity

    f = RADAR.center_frequency
    paths = RoomTracer(load_room(plate_room(R)), f, SPECULAR_ONLY).trace((0, 0, 0))
    assert len(paths) == 1 and paths.depth[0] == 1
    assert paths.tau[0] * C / 2 == pytest.approx(R, abs=1e-6)
    eps, sig = permittivity("metal", f)
    eta = np.sqrt(eps - 1j * sig / (2 * np.pi * f * 8.8541878128e-12))
    gamma2 = abs((1 - eta) / (1 + eta)) ** 2                         # 0.9983
    lam = C / f
    sigma = np.pi * R ** 2 * gamma2
    expected = lam ** 2 * sigma / ((4 * np.pi) ** 3 * R ** 4)
    # 1e-4: float32 amplitudes (measured 3e-7 relative)
    assert np.abs(paths.a[0]) ** 2 == pytest.approx(expected, rel=1e-4)


@pytest.mark.parametrize("yaw", [-15.0, 10.0, 25.0])
def test_rotated_plate_azimuth_from_phase_slope(plate_room, yaw):
    paths = RoomTracer(load_room(plate_room(2.0, yaw)), RADAR.center_frequency, SPECULAR_ONLY).trace((0, 0, 0))
    prof, _, k = peak(Synthesizer(RADAR).clean_frame(paths, pose()).numpy())
    rx = prof[0, 0, :, k]
    slope = np.angle(np.sum(rx[1:] * np.conj(rx[:-1])))
    # the specular point of a plate turned by yaw lies along the plate normal, at azimuth yaw;
    # RX spacing d along -y: phase step 2 pi f d sin(az) / c
    d = RADAR.rx_positions[0, 1] - RADAR.rx_positions[1, 1]
    sin_az = slope / (2 * np.pi * RADAR.center_frequency * d / 299_792_458.0)
    assert sin_az == pytest.approx(np.sin(np.radians(yaw)), abs=0.02)


def test_eighth_wavelength_move_rotates_phase_by_quarter_turn(plate_room):
    tracer = RoomTracer(load_room(plate_room(2.0)), RADAR.center_frequency, SPECULAR_ONLY)
    syn = Synthesizer(RADAR)
    dx = RADAR.wavelength / 8
    p0, _, k = peak(syn.clean_frame(tracer.trace((0, 0, 0)), pose()).numpy())
    p1, _, _ = peak(syn.clean_frame(tracer.trace((dx, 0, 0)), pose(dx)).numpy())
    assert np.angle(p1[0, 0, 0, k] / p0[0, 0, 0, k]) == pytest.approx(-np.pi / 2, abs=0.05)


def test_oblique_wall_returns_only_with_diffuse_scattering(plate_room):
    room = load_room(plate_room(2.5, 50.0, PLASTER))
    spec = RoomTracer(room, RADAR.center_frequency, SPECULAR_ONLY).trace((0, 0, 0))
    both = RoomTracer(room, RADAR.center_frequency, TraceOptions(rays=20_000, diffuse=True)).trace((0, 0, 0))
    syn = Synthesizer(RADAR)
    e_spec = np.sum(np.abs(syn.clean_frame(spec, pose()).numpy()) ** 2)
    e_both = np.sum(np.abs(syn.clean_frame(both, pose()).numpy()) ** 2)
    assert np.any(both.kind & DIFFUSE)
    assert e_both > 0 and e_spec < 1e-3 * e_both
    # the diffuse energy comes from the wall: its range profile peaks between the wall's nearest and
    # farthest points in view
    # The 2 x 1 m plate's face, turned 50 deg about its centre 2.5 m ahead, spans 1.85 m (its near edge)
    # to 3.37 m (its far corners); one range bin either way for the peak's width.
    prof, ranges, k = peak(syn.clean_frame(both, pose()).numpy())
    assert 1.85 - RADAR.range_bin <= ranges[k] <= 3.37 + RADAR.range_bin


def test_paths_carried_by_geometry_match_retracing(box_room):
    """Specular paths traced at p0 and carried 5 cm (a few frames of hand motion) to p1 give the same
    frame as tracing at p1."""
    tracer = RoomTracer(load_room(box_room), RADAR.center_frequency, SPECULAR_ONLY)
    syn = Synthesizer(RADAR)
    p0, p1 = np.array([-0.5, 0.3, 1.2]), np.array([-0.46, 0.33, 1.21])
    T1 = pose(*p1)
    carried = syn.clean_frame(tracer.trace(p0), T1).numpy()
    traced = syn.clean_frame(tracer.trace(p1), T1).numpy()
    coherence = np.abs(np.vdot(carried, traced)) / (np.linalg.norm(carried) * np.linalg.norm(traced))
    assert coherence > 0.95
    # and not trivially: not carrying (synthesising at p1 with p0's delays) decorrelates
    stale = ReturnPaths(**{**tracer.trace(p0).__dict__})
    stale.origin = p1
    stale.first = stale.first + (p1 - p0)
    stale.last = stale.last + (p1 - p0)
    s = syn.clean_frame(stale, T1).numpy()
    assert np.abs(np.vdot(s, traced)) / (np.linalg.norm(s) * np.linalg.norm(traced)) < 0.8


def test_a_room_in_memory_traces_like_its_scene_folder(box_room):
    """scenes.Room is the simulator's one room type: read from a folder (Sionna reads its PLYs) or only in
    memory (the tracer writes its meshes first); same geometry, same paths."""
    room, in_memory = load_room(box_room), load_room(box_room)
    in_memory._mesh_files = None                       # as a room built by scenes.generate, never saved
    assert room.mesh_files is not None and in_memory.mesh_files is None
    p = (-0.5, 0.3, 1.2)
    a = RoomTracer(room, RADAR.center_frequency, SPECULAR_ONLY).trace(p)
    b = RoomTracer(in_memory, RADAR.center_frequency, SPECULAR_ONLY).trace(p)
    assert len(a) > 0
    np.testing.assert_array_equal(a.tau, b.tau)
    np.testing.assert_array_equal(a.a, b.a)


def test_thin_multibounce_diffuse_keeps_the_budget_the_power_and_the_rest():
    from sim.fmcw import SPECULAR
    from sim.raytrace import thin_multibounce_diffuse

    rng = np.random.default_rng(0)
    n = 10_000
    p = ReturnPaths.point_scatterers(rng.uniform(1, 4, (n + 10, 3)), np.exp(2j * np.pi * rng.random(n + 10)) * 1e-3,
                                     (0, 0, 0))
    p.kind[:] = DIFFUSE
    p.depth[:n] = 2                                       # multi-bounce diffuse
    p.kind[n:], p.depth[n:] = SPECULAR, 1                 # 10 specular paths, left alone
    out = thin_multibounce_diffuse(p, 300, seed=1)
    multi = (out.kind == DIFFUSE) & (out.depth == 2)
    assert 250 <= multi.sum() <= 350                       # binomial: 300 +- 17
    # equal amplitudes: q = 0.03 each, so the kept ones carry 1/0.03 times their power: the total is kept
    assert np.sum(np.abs(out.a[multi]) ** 2) == pytest.approx(n * 1e-6, rel=0.15)
    np.testing.assert_array_equal(out.a[~multi], p.a[n:])
    assert len(thin_multibounce_diffuse(p, 300, seed=1)) == len(out)          # deterministic per seed
    assert thin_multibounce_diffuse(p, n + 5, seed=1) is p                      # under budget: unchanged


def test_trace_reads_the_solver_buffer_as_sionna_paths_would_give_it(box_room):
    """RoomTracer.trace reads the solver's PathsBuffer (no sionna.rt.Paths tensors, whose kernels Dr.Jit
    recompiled at every new path count): every field equals the conversion of Sionna's own Paths, bitwise, with
    diffuse, multi-bounce and specular paths present."""
    from sim.raytrace import to_return_paths

    tracer = RoomTracer(load_room(box_room), RADAR.center_frequency, TraceOptions(rays=4000, multibounce_diffuse=None))
    mi = tracer._mi
    for p, seed in (((-0.5, 0.3, 1.2), 3), ((0.4, -0.2, 1.0), 11)):
        new = tracer.trace(p, seed=seed)
        tracer._tx.position = mi.Point3f(*p)
        tracer._rx.position = mi.Point3f(*p)
        sionna_paths = tracer.solver(tracer.scene, max_depth=2, samples_per_src=4000, max_num_paths_per_src=10_000,
                                     los=False, specular_reflection=True, diffuse_reflection=True, refraction=True,
                                     synthetic_array=True, seed=seed)
        old = to_return_paths(sionna_paths, np.asarray(p, float))
        assert len(new) > 100 and (new.kind & DIFFUSE).any() and (new.depth == 2).any()
        for name in ("a", "tau", "origin", "first", "last", "first_slides", "last_slides", "kind", "depth"):
            np.testing.assert_array_equal(getattr(new, name), getattr(old, name), err_msg=name)


def test_a_new_pose_and_seed_reuse_the_compiled_kernels(box_room):
    """Nothing pose-, seed- or path-count-dependent is a literal in the trace's kernels: two traces from different
    positions with different seeds (and path counts) launch kernels of identical IR, so each keyframe of a scan
    runs cached kernels instead of compiling new ones (LLVM compilation cost more than the trace)."""
    import drjit as dr

    tracer = RoomTracer(load_room(box_room), RADAR.center_frequency, TraceOptions(rays=4000))
    tracer.trace((0.1, 0.1, 1.1), seed=1)
    hashes, counts = [], []
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        for p, seed in (((-0.5, 0.3, 1.2), 3), ((0.4, -0.2, 1.0), 11)):
            dr.kernel_history_clear()
            counts.append(len(tracer.trace(p, seed=seed)))
            hashes.append([k["hash"] for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT])
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert counts[0] != counts[1] and len(hashes[0]) > 5
    assert hashes[0] == hashes[1]


def test_a_second_live_tracer_warns_and_a_freed_one_does_not(box_room):
    """A live scene slows every other scene's traces (sim.raytrace._LIVE): creating a tracer while another
    is alive warns; once it is freed, a new one does not."""
    import gc
    import warnings

    from sim.raytrace import SlowTraceWarning

    room = load_room(box_room)
    gc.collect()   # tracers of earlier tests
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first = RoomTracer(room, IWR6843ISK.center_frequency)
        assert not [w for w in caught if w.category is SlowTraceWarning]
        second = RoomTracer(room, IWR6843ISK.center_frequency)
        slow = [w for w in caught if w.category is SlowTraceWarning]
        assert len(slow) == 1 and "1 other RoomTracer" in str(slow[0].message)
        del first, second
        gc.collect()
        caught.clear()
        third = RoomTracer(room, IWR6843ISK.center_frequency)
        assert not [w for w in caught if w.category is SlowTraceWarning]
        del third
