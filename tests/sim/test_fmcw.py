"""FMCW synthesis against analytic answers (point scatterers: no ray tracing needed)."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from millipcd.imaging import range_fft
from millipcd.radar import C, IWR6843ISK
from sim.fmcw import FrontEnd, ReturnPaths, Synthesizer
from sim.receiver import Receiver

RADAR = IWR6843ISK.replace(num_loops=2)
IDENTITY = np.eye(4)


def pose_at(x=0.0, y=0.0, z=0.0):
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def one_target(point, amp=1e-4):
    return ReturnPaths.point_scatterers([point], [amp], origin=(0, 0, 0))


@pytest.mark.parametrize("R", [0.8, 2.0, 3.7, 6.3])
def test_range_peak_at_beat_frequency(R):
    syn = Synthesizer(RADAR)
    adc = syn.frame(one_target((R, 0, 0)), IDENTITY, noise=False)
    prof, ranges = range_fft(adc, RADAR, pad=1)
    k = int(np.argmax(np.abs(prof[0, 0, 0])))
    expected_bin = RADAR.beat_frequency(R) / RADAR.sample_rate * RADAR.num_samples   # 2RS/c in bins
    assert abs(k - expected_bin) <= 1.0
    assert abs(ranges[k] - R) <= RADAR.range_bin


def test_quarter_wave_move_rotates_phase_by_half_pi():
    syn = Synthesizer(RADAR)
    R, lam = 2.0, RADAR.wavelength
    paths = one_target((R, 0, 0))
    p0 = range_fft(syn.clean_frame(paths, pose_at(0)).numpy(), RADAR, pad=4)[0]
    p1 = range_fft(syn.clean_frame(paths, pose_at(lam / 8)).numpy(), RADAR, pad=4)[0]
    k = int(np.argmax(np.abs(p0[0, 0, 0])))
    dphi = np.angle(p1[0, 0, 0, k] / p0[0, 0, 0, k])
    # closer by lambda/8 -> round trip shorter by lambda/4 -> phase (TI sign, +2 pi f tau) falls by pi/2
    assert dphi == pytest.approx(-np.pi / 2, abs=0.05)


@pytest.mark.parametrize("azimuth_deg", [-30.0, -10.0, 0.0, 20.0, 45.0])
def test_azimuth_from_phase_slope(azimuth_deg):
    syn = Synthesizer(RADAR)
    phi = np.radians(azimuth_deg)
    R = 3.0
    paths = one_target((R * np.cos(phi), R * np.sin(phi), 0))
    prof = range_fft(syn.clean_frame(paths, IDENTITY).numpy(), RADAR, pad=4)[0]
    k = int(np.argmax(np.abs(prof[0, 0, 0])))
    rx = prof[0, 0, :, k]                           # TX1, 4 RX
    slope = np.angle(np.sum(rx[1:] * np.conj(rx[:-1])))
    # RX j sits at -j * d along y (d = half wavelength at 62 GHz): phase step = 2 pi f d sin(phi) / c
    d = RADAR.rx_positions[0, 1] - RADAR.rx_positions[1, 1]
    sin_est = slope * C / (2 * np.pi * RADAR.center_frequency * d)
    assert sin_est == pytest.approx(np.sin(phi), abs=0.02)


def test_fast_synthesis_matches_exact():
    syn = Synthesizer(RADAR)
    rng = np.random.default_rng(0)
    pts = rng.uniform([0.5, -2, -1], [5, 2, 1], size=(40, 3))
    paths = ReturnPaths.point_scatterers(pts, rng.normal(size=40) * 1e-4, origin=(0, 0, 0))
    T = pose_at(0.1, 0.05, 0)
    fast = syn.clean_frame(paths, T, velocity=(0.8, 0.3, 0)).numpy()
    exact = syn.clean_frame(paths, T, velocity=(0.8, 0.3, 0), exact=True).numpy()
    err = np.linalg.norm(fast - exact) / np.linalg.norm(exact)
    assert err < 0.01


def test_motion_within_frame_gives_doppler_phase():
    radar = IWR6843ISK.replace(num_loops=8)
    syn = Synthesizer(radar)
    R, v = 2.0, -0.5                                 # approaching at 0.5 m/s
    clean = syn.clean_frame(one_target((R, 0, 0)), IDENTITY, velocity=(-v, 0, 0)).numpy()
    prof = range_fft(clean, radar, pad=4)[0]
    k = int(np.argmax(np.abs(prof[0, 0, 0])))
    loops = prof[:, 0, 0, k]
    step = np.angle(np.sum(loops[1:] * np.conj(loops[:-1])))
    t_loop = radar.chirp_period * radar.num_tx
    expected = -2 * np.pi * radar.center_frequency * 2 * (-v) * t_loop / C   # range shrinks -> phase falls
    assert step == pytest.approx(expected, abs=0.02)


def test_noise_level_and_quantisation():
    fe = FrontEnd(adc_noise_rms=5.0, receiver=Receiver.off())   # thermal noise alone: no leakage, floor, DC
    syn = Synthesizer(RADAR, fe)
    g = torch.Generator().manual_seed(3)
    adc = syn.frame(ReturnPaths.point_scatterers(np.zeros((0, 3)), [], (0, 0, 0)), IDENTITY, generator=g)
    assert adc.dtype == np.complex64
    assert np.all(adc.real == np.round(adc.real)) and np.all(adc.imag == np.round(adc.imag))
    assert np.std(adc.real) == pytest.approx(5.0, rel=0.1)
    # a huge return clips at the 16-bit limits
    loud = syn.frame(one_target((1.0, 0, 0), amp=10.0), IDENTITY, noise=False)
    assert loud.real.max() == 32767 and loud.real.min() == -32768


def test_snr_of_a_mirror_at_two_metres_is_the_radar_equation_figure():
    """Known answer, worked by hand from the front end's datasheet-like defaults (12 dBm TX, 6 dBi per
    element, 12 dB noise figure, fs = 7.2 MHz) for a flat metal mirror 2 m ahead on boresight:
    Pr = Pt G^2 lambda^2 sigma / ((4 pi)^3 R^4) with lambda = c / 62.07 GHz = 4.830 mm and the mirror's
    sigma = pi R^2 (what Sionna traces for a plate, tests/sim/test_raytrace.py): Pr = 2.319e-9 W;
    noise k T0 F fs = 1.381e-23 * 290 * 15.85 * 7.2e6 = 4.569e-13 W; SNR per IF sample 5076 (37.06 dB) at
    the mixer. The IF high-pass filters (first order at 175 and 350 kHz) pass |H|^2 = 1 / ((1 + (175 / 1334)^2)
    (1 + (350 / 1334)^2)) = 0.9198 of it at the beat 2 R S / c = 1.334 MHz: 4669 (36.69 dB) at the ADC.
    The path amplitude is the mirror image's, lambda / (4 pi 2R). Tolerance: float32 samples."""
    R, lam = 2.0, C / RADAR.center_frequency
    assert lam == pytest.approx(4.830e-3, rel=1e-3)
    syn = Synthesizer(RADAR, FrontEnd(adc_noise_rms=4.0))
    clean = syn.clean_frame(one_target((R, 0, 0), amp=lam / (4 * np.pi * 2 * R)), IDENTITY).numpy()
    snr = np.mean(np.abs(clean * syn.counts_per_unit) ** 2) / (2 * 4.0 ** 2)   # noise: 4 counts rms per I, Q
    assert snr == pytest.approx(5076 * 0.9198, rel=1e-3)
    off = Synthesizer(RADAR, FrontEnd(adc_noise_rms=4.0, receiver=replace(Receiver(), hpf=False)))
    clean = off.clean_frame(one_target((R, 0, 0), amp=lam / (4 * np.pi * 2 * R)), IDENTITY).numpy()
    assert np.mean(np.abs(clean * off.counts_per_unit) ** 2) / (2 * 4.0 ** 2) == pytest.approx(5076, rel=1e-3)


@pytest.mark.parametrize("exact, tolerance", [(True, 2e-7), (False, 1e-5)])
def test_synthesiser_agrees_with_the_analytic_point_targets(exact, tolerance):
    """sim.fmcw and millipcd.testing.synthetic (two implementations of the de-chirped IF) give the same
    frame for the same point paths, once the synthesiser's antenna pattern and TX power are divided out of
    the path amplitudes (and the IF high-pass filter switched off: both are the IF at the mixer). Tolerances
    (max error / max sample): float32 rounding, measured 5.5e-8 for the exact sum, 2.4e-6 for the fast one
    (256 float32 phasor products in its beat-tone tables)."""
    from millipcd.testing.synthetic import look_at, point_target_adc
    from sim.fmcw import antenna_amplitude

    radar = IWR6843ISK.replace(num_loops=2)
    rng = np.random.default_rng(0)
    T = look_at([0.3, -0.2, 1.1], [3, 0.5, 0.8])
    pts = T[:3, 3] + rng.uniform([1, -2, -1], [6, 2, 1], size=(20, 3))
    amps = rng.normal(size=20) + 1j * rng.normal(size=20)
    syn = Synthesizer(radar, FrontEnd(receiver=replace(Receiver(), hpf=False)))
    gain = antenna_amplitude(torch.as_tensor((pts - T[:3, 3]) @ T[:3, :3]), syn.fe).numpy() ** 2   # TX and RX
    paths = ReturnPaths.point_scatterers(pts, np.conj(amps) / (gain * syn.amp_scale), origin=T[:3, 3])
    ref = point_target_adc(radar, pts, T, amplitudes=amps, spreading=False)[0]
    x = syn.clean_frame(paths, T, exact=exact).numpy()
    assert np.abs(x - ref).max() / np.abs(ref).max() < tolerance


def _random_paths(rng, n):
    """n point-like paths 0.5-6 m ahead with random complex amplitudes; a third of the first ends and a
    quarter of the last ends slide (specular), as the traced paths' mix does."""
    pts = rng.uniform([0.5, -3, -1], [6, 3, 1.5], size=(n, 3))
    far = pts + rng.normal(scale=0.5, size=(n, 3))
    paths = ReturnPaths.point_scatterers(pts, (rng.normal(size=n) + 1j * rng.normal(size=n)) * 1e-4, (0, 0, 0))
    paths.last[:] = far
    paths.tau += (np.linalg.norm(far, axis=1) - np.linalg.norm(pts, axis=1)) / C
    paths.first_slides[: n // 3] = True
    paths.last_slides[: n // 4] = True
    return paths


@pytest.mark.parametrize("loops, n_paths", [(4, 700), (16, 50), (2, 1)])
def test_clean_frame_matches_the_reference_implementation(loops, n_paths):
    """The synthesiser equals millipcd.testing.reference_fmcw (the first per-path implementation, same model)
    to float32 rounding on random paths, poses and velocities, and both depart from the exact sum alike (the
    beat held at the frame centre: up to 2.4 % at 16 loops and 1 m/s, 0.6 % at 4 loops).
    Tolerance: max error / max sample; measured 5.6e-7 (700 paths, 4 loops): beat tables by doubling
    against the reference's cumulative product, and float64 sums in another order."""
    from millipcd.testing.reference_fmcw import reference_clean_frame

    radar = IWR6843ISK.replace(num_loops=loops)
    rng = np.random.default_rng(loops)
    syn = Synthesizer(radar)
    for _ in range(3):
        paths = _random_paths(rng, n_paths)
        T = pose_at(*rng.uniform(-0.2, 0.2, 3))
        v = rng.uniform(-1, 1, 3)
        x = syn.clean_frame(paths, T, velocity=v).numpy()
        ref = reference_clean_frame(syn, paths, T, velocity=v).numpy()
        assert np.abs(x - ref).max() / np.abs(ref).max() < 3e-6
        exact = syn.clean_frame(paths, T, velocity=v, exact=True).numpy()
        err, err_ref = (np.linalg.norm(y - exact) / np.linalg.norm(exact) for y in (x, ref))
        assert err < 0.03 and abs(err - err_ref) < 1e-5     # the model's own approximation, unchanged


def test_clean_frame_follows_new_paths_and_reuses_its_buffers():
    """The prepared paths and work arrays carried between frames never leak into the next paths' frame."""
    from millipcd.testing.reference_fmcw import reference_clean_frame

    rng = np.random.default_rng(5)
    syn = Synthesizer(RADAR)
    a, b = _random_paths(rng, 30), _random_paths(rng, 30)
    for paths in (a, b, a):
        x = syn.clean_frame(paths, IDENTITY).numpy()
        ref = reference_clean_frame(syn, paths, IDENTITY).numpy()
        assert np.abs(x - ref).max() / np.abs(ref).max() < 3e-6
