"""The receiver model (sim.receiver) against known answers: each part on its own, and switched off."""

import math

import numpy as np
import pytest
import torch

from millipcd.imaging import adcstats
from millipcd.radar import C, IWR6843ISK
from sim.fmcw import FrontEnd, ReturnPaths, Synthesizer, antenna_amplitude
from sim.receiver import Receiver, ReceiverModel

RADAR = IWR6843ISK.replace(num_loops=16)
NONE = ReturnPaths.point_scatterers(np.zeros((0, 3)), [], (0, 0, 0))
OFF = Receiver.off()


def only(**on):
    """A receiver with every part off but the ones named (with their settings)."""
    flags = {k: False for k in ("hpf", "leakage", "floor", "dc", "iq", "pattern")}
    flags.update(on)
    return Receiver(**flags)


def target(R=2.0, amp=1e-4):
    return ReturnPaths.point_scatterers([(R, 0, 0)], [amp], origin=(0, 0, 0))


def frame(receiver, paths=NONE, noise=False, seed=0, radar=RADAR, **fe):
    syn = Synthesizer(radar, FrontEnd(receiver=receiver, **fe))
    return syn.frame(paths, np.eye(4), generator=torch.Generator().manual_seed(seed), noise=noise)


def test_everything_off_and_no_noise_is_exactly_zero():
    assert not np.any(frame(OFF))


@pytest.mark.parametrize("hpf", [False, True])
def test_leakage_tone_at_the_coupling_range_and_level(hpf):
    # leakage_dbfs is the level measured on (filtered) real data: the same with the IF filter on
    rx = only(leakage=True, hpf=hpf)
    x = frame(rx)
    # the loops' mean, zero-padded x16 Hann spectrum: the tone's frequency and amplitude
    m = x.astype(np.complex128).mean(0)
    w = np.hanning(RADAR.num_samples)
    Z = np.fft.fft(m * w, n=16 * RADAR.num_samples, axis=-1) / (w.sum() * 2 ** 15)
    p = (np.abs(Z) ** 2).mean(axis=(0, 1))
    k = np.argmax(p[: 16 * 10]) / 16
    assert k * RADAR.range_bin == pytest.approx(rx.leakage_range, abs=RADAR.range_bin / 8)
    assert 10 * np.log10(p.max()) == pytest.approx(rx.leakage_dbfs, abs=0.3)
    # channels differ (board-fixed spread), and it is absent when switched off
    per = 10 * np.log10((np.abs(Z) ** 2).max(-1))
    assert per.std() > 2.0
    assert not np.any(frame(only()))


def test_static_floor_does_not_average_down_over_loops_but_thermal_noise_does():
    L = RADAR.num_loops
    paths = target(2.0, 1e-4)
    floor = frame(only(floor=True), paths)                           # floor alone, no thermal noise
    pm_chirp, pm_coh = adcstats.peak_to_median_per_chirp(floor), adcstats.peak_to_median_coherent(floor)
    assert abs(pm_coh - pm_chirp) < 1.0
    thermal = frame(only(), paths, noise=True)                       # thermal noise alone
    gain = adcstats.peak_to_median_coherent(thermal) - adcstats.peak_to_median_per_chirp(thermal)
    assert gain == pytest.approx(10 * np.log10(L), abs=1.5)
    # its level: floor_dbc of the clean power per sample
    clean = frame(only(), paths).astype(np.complex128)
    extra = floor.astype(np.complex128) - clean
    ratio = 10 * np.log10(np.mean(np.abs(extra) ** 2) / np.mean(np.abs(clean) ** 2))
    assert ratio == pytest.approx(Receiver().floor_dbc, abs=0.3)


def test_static_floor_varies_from_frame_to_frame_by_the_set_share():
    rx = only(floor=True, floor_variation=0.25)
    a = frame(rx, target(), seed=1).astype(np.complex128) - frame(only(), target()).astype(np.complex128)
    b = frame(rx, target(), seed=2).astype(np.complex128) - frame(only(), target()).astype(np.complex128)
    corr = np.abs(np.vdot(a, b)) / np.sqrt(np.vdot(a, a).real * np.vdot(b, b).real)
    assert corr == pytest.approx(0.75, abs=0.05)
    assert np.array_equal(frame(rx, target(), seed=1), frame(rx, target(), seed=1))   # deterministic


def test_dc_offset_gives_the_set_mean():
    x = frame(only(dc=True, dc_counts=20.0))
    assert np.abs(x.mean(axis=(0, 3))) == pytest.approx(np.full((3, 4), 20.0), abs=0.75)  # rounding of I, Q
    assert adcstats.dc_offset(x) == pytest.approx(20.0, abs=0.5)


@pytest.mark.parametrize("gain, phase_deg", [(0.015, 0.63), (0.05, 2.0), (0.0, 3.0)])
def test_iq_imbalance_gives_the_set_image_level(gain, phase_deg):
    # white noise through the imbalanced mixer; 64 loops: 16384 samples per channel keep the blind estimate's
    # own noise (|E[y^2]| / E[|y|^2] ~ 1 / sqrt(n)) well under the smallest image here
    x = frame(only(iq=True, iq_gain=gain, iq_phase_deg=phase_deg), noise=True, adc_noise_rms=200.0,
              radar=IWR6843ISK.replace(num_loops=64))
    expected = adcstats.iq_image_ratio_db(gain, math.radians(phase_deg))
    assert adcstats.image_level_db(x) == pytest.approx(expected, abs=1.0)


def test_default_image_level_is_the_measured_one():
    r = Receiver()
    assert adcstats.iq_image_ratio_db(r.iq_gain, math.radians(r.iq_phase_deg)) == pytest.approx(-41.1, abs=0.5)


@pytest.mark.parametrize("level_db", [-34.3, -41.1, -50.0])
def test_with_image_db_calibrates_a_board(level_db):
    # a board's own image level (the grid board's -34.3 dB, the eyes board's -41.1): the gain-to-phase share
    # of the default stays, the closed form gives the level, and the blind estimate reads it back
    r = Receiver().with_image_db(level_db)
    assert r.image_db() == pytest.approx(level_db, abs=1e-6)
    assert r.iq_phase_deg / r.iq_gain == pytest.approx(Receiver().iq_phase_deg / Receiver().iq_gain)
    assert (r.leakage_dbfs, r.floor_dbc, r.dc_counts, r.seed) == (Receiver().leakage_dbfs, Receiver().floor_dbc,
                                                                  Receiver().dc_counts, Receiver().seed)
    if level_db > -42:   # the blind estimate's resolution on 16384 samples per channel (see the test above)
        x = frame(only(iq=True, iq_gain=r.iq_gain, iq_phase_deg=r.iq_phase_deg), noise=True, adc_noise_rms=200.0,
                  radar=IWR6843ISK.replace(num_loops=64))
        assert adcstats.image_level_db(x) == pytest.approx(level_db, abs=1.0)
    with pytest.raises(ValueError):
        Receiver().with_image_db(0.0)


def test_antenna_pattern_half_power_in_both_planes():
    fe = FrontEnd()
    g0 = 10 ** (fe.antenna_gain_dbi / 10)

    def gain(az, el, fe=fe):
        a, e = np.radians(az), np.radians(el)
        d = torch.tensor([[np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)]])
        return float(antenna_amplitude(d, fe)[0] ** 2) / g0

    assert gain(0, 0) == pytest.approx(1.0)
    assert gain(60, 0) == pytest.approx(0.5, rel=1e-3) and gain(-60, 0) == pytest.approx(0.5, rel=1e-3)
    assert gain(0, 30) == pytest.approx(0.5, rel=1e-3) and gain(0, -30) == pytest.approx(0.5, rel=1e-3)
    assert gain(0, 60) < 0.05                                       # floors and ceilings: much weaker
    off = FrontEnd(receiver=only())                                 # pattern off: the plain symmetric cos
    assert gain(0, 60, off) == pytest.approx(0.5, rel=0.02) and gain(60, 0, off) == pytest.approx(0.5, rel=0.02)
    assert gain(180, 0) == pytest.approx(10 ** (fe.back_lobe_db / 10))


@pytest.mark.parametrize("exact", [False, True])
def test_doppler_phase_step_runs_at_the_centre_frequency(exact):
    """A target approached at v: the range-FFT peak's phase steps by -4 pi v T f_c / c between the chirps of
    one TX (T = n_tx chirp periods), f_c the centre of the sampled ramp; the sampling-start frequency
    (2.9 % lower) would be 0.07 rad off at this speed (near the unambiguous 8.6 m/s)."""
    radar = IWR6843ISK.replace(num_loops=8)
    syn = Synthesizer(radar, FrontEnd(receiver=OFF))
    v = 7.0
    clean = syn.clean_frame(target(2.0), np.eye(4), velocity=(v, 0, 0), exact=exact).numpy()
    w = np.hanning(radar.num_samples)
    prof = np.fft.fft(clean[:, 0, 0] * w, axis=-1)
    k = int(np.argmax(np.abs(prof[0])))
    step = np.angle(np.sum(prof[1:, k] * np.conj(prof[:-1, k])))
    T = radar.chirp_period * radar.num_tx

    def expected(f):
        return np.angle(np.exp(-1j * 4 * np.pi * v * T * f / C))

    assert np.angle(np.exp(1j * (step - expected(radar.center_frequency)))) == pytest.approx(0.0, abs=0.01)
    assert abs(np.angle(np.exp(1j * (step - expected(radar.sampling_start_frequency))))) > 0.05
    # the range (beat) stays right: the peak at the target's bin
    assert abs(k - radar.beat_frequency(2.0) / radar.sample_rate * radar.num_samples) <= 1.0


def test_receiver_travels_in_the_sim_config_provenance():
    from sim.simulate import SimConfig

    d = SimConfig().to_dict()
    assert d["front_end"]["receiver"]["leakage"] is True and d["front_end"]["receiver"]["floor_dbc"] == -16.7
    assert SimConfig(front_end=FrontEnd(receiver=OFF)).to_dict() != d


# the grid recording's chirp (profileCfg 0 60 7 6 133 0 0 29.982 1 256 2047 0 0 30): ~200 kHz of beat per metre
GRID = IWR6843ISK.replace(slope=29.982e12, sample_rate=2.047e6, adc_start_time=6e-6, ramp_end_time=133e-6,
                          num_loops=4, frame_period=0.1)


def _first_order_db(f, corners):
    """Known answer: |H| [dB] of first-order high-passes, |j f / fc / (1 + j f / fc)| = f / sqrt(f^2 + fc^2)."""
    return sum(20 * math.log10(f / math.hypot(f, fc)) for fc in corners)


@pytest.mark.parametrize("radar", [GRID, GRID.replace(hpf1_corner=700e3, hpf2_corner=2.8e6), RADAR])
@pytest.mark.parametrize("R", [0.25, 0.6, 1.5, 4.0])
def test_hpf_scales_a_point_target_by_the_filter_at_its_beat(radar, R):
    """A point target at range R: its range-FFT peak with the filter on over off is |H(2 R S / c)| of the
    radar's two corners (first order each), within 0.1 dB; the off frame is the ideal IF (unchanged)."""
    def peak(rx):
        syn = Synthesizer(radar, FrontEnd(receiver=rx))
        x = syn.clean_frame(target(R, 1e-3), np.eye(4)).numpy().astype(np.complex128)
        return np.abs(np.fft.fft(x, axis=-1)).max(-1).mean()

    f = 2 * R * radar.slope / C
    got = 20 * np.log10(peak(only(hpf=True)) / peak(only()))
    assert got == pytest.approx(_first_order_db(f, (radar.hpf1_corner, radar.hpf2_corner)), abs=0.1)


def test_hpf_shapes_the_static_floor_but_not_the_thermal_noise():
    """The floor (it enters at the antenna) has the power spectrum |H(k fs / N)|^2 over the range bins; the
    thermal noise (IF amplifier and ADC, after the filter) stays white, as on the real boards."""
    n, ch = GRID.num_samples, 4096
    model = ReceiverModel(only(floor=True, hpf=True, floor_variation=0.0), GRID, full_scale=2.0 ** 15)
    x = torch.ones((1, ch, n), dtype=torch.complex64)                 # some scene power for the floor to follow
    floor = (model.add_analog(x, None) - x).numpy().astype(np.complex128)
    p = (np.abs(np.fft.fft(floor, axis=-1)) ** 2).mean(axis=(0, 1))
    h_db = np.array([-np.inf] + [_first_order_db(k * GRID.sample_rate / n, (GRID.hpf1_corner, GRID.hpf2_corner))
                                 for k in range(1, n)])
    white = np.median(10 * np.log10(p[n // 2:]) - h_db[n // 2:])    # the unshaped level
    for k in (1, 2, 4, 8, 16, 32, 64):
        assert 10 * np.log10(p[k]) - white == pytest.approx(h_db[k], abs=0.5)
    noise = frame(only(hpf=True), noise=True, radar=GRID.replace(num_loops=64), adc_noise_rms=50.0)
    q = (np.abs(np.fft.fft(noise.astype(np.complex128), axis=-1)) ** 2).reshape(-1, n).mean(0)
    assert 10 * np.log10(q[1:5].mean() / np.median(q[n // 2:])) == pytest.approx(0.0, abs=0.5)
