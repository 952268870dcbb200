"""The receiver model (sim.receiver) against known answers: each part on its own, and switched off."""

import math

import numpy as np
import pytest
import torch

from millipcd.imaging import adcstats
from millipcd.radar import C, IWR6843ISK
from sim.fmcw import FrontEnd, ReturnPaths, Synthesizer, antenna_amplitude
from sim.receiver import Receiver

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


def test_leakage_tone_at_the_coupling_range_and_level():
    rx = only(leakage=True)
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
    off = FrontEnd(receiver=only())                                 # the old symmetric cos pattern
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
    assert d["front_end"]["receiver"]["leakage"] is True and d["front_end"]["receiver"]["floor_dbc"] == -17.3
    assert SimConfig(front_end=FrontEnd(receiver=OFF)).to_dict() != d
