"""millipcd.imaging.adcstats on signals whose statistics are known exactly."""

import math

import numpy as np
import pytest

from millipcd.imaging import adcstats as A

L, T, R, N = 8, 3, 4, 256
n = np.arange(N)


def tone(amp, k, phase=0.0):
    """A complex tone of ``amp`` counts at bin ``k`` (float: off-grid), identical in every chirp."""
    return np.broadcast_to(amp * np.exp(1j * (2 * np.pi * k * n / N + phase)), (L, T, R, N)).astype(np.complex128)


def noise(sigma, seed=0):
    """Complex white noise, ``sigma`` counts per I and Q."""
    g = np.random.default_rng(seed)
    return sigma * (g.normal(size=(L, T, R, N)) + 1j * g.normal(size=(L, T, R, N)))


@pytest.mark.parametrize("amp, k", [(32768.0, 40), (327.68, 10), (1000.0, 100)])
def test_a_tone_reads_its_dbfs_at_its_bin(amp, k):
    p = A.coherent_profile(tone(amp, k))
    assert int(np.argmax(p[0, 0])) == k
    assert 10 * np.log10(p[0, 0, k]) == pytest.approx(20 * np.log10(amp / 2 ** 15), abs=1e-6)


def test_leakage_finds_the_near_tone_and_its_level():
    level, k = A.leakage(tone(33.0, 3) + tone(500.0, 60))
    assert k == 3.0 and level == pytest.approx(20 * np.log10(33.0 / 2 ** 15), abs=1e-3)   # the other's sidelobe


def test_leakage_between_bins_reads_its_true_amplitude():
    level, k = A.leakage(tone(33.0, 2.5))
    assert k == pytest.approx(2.5, abs=1 / 16) and level == pytest.approx(20 * np.log10(33.0 / 2 ** 15), abs=0.05)


def test_noise_floor_of_white_noise():
    sigma = 5.0
    x = noise(sigma) + tone(3000.0, 50)                         # static parts cancel in loop differences
    w = np.hanning(N)
    mean_bin = 2 * sigma ** 2 * (w ** 2).sum() / w.sum() ** 2 / 2 ** 30
    expected = 10 * np.log10(mean_bin * math.log(2))            # the median of an exponential = ln 2 x mean
    assert A.noise_floor_dbfs(x) == pytest.approx(expected, abs=0.2)


def test_thermal_noise_averages_down_over_loops_a_static_floor_does_not():
    x = tone(1000.0, 50) + noise(5.0)
    assert A.peak_to_median_coherent(x) - A.peak_to_median_per_chirp(x) == pytest.approx(10 * np.log10(L), abs=1.0)
    static = tone(1000.0, 50) + np.broadcast_to(noise(5.0)[0], (L, T, R, N))
    assert A.peak_to_median_coherent(static) == pytest.approx(A.peak_to_median_per_chirp(static), abs=0.01)


def test_dc_offset():
    assert A.dc_offset(tone(100.0, 20) + (3 - 4j)) == pytest.approx(5.0, abs=1e-9)


@pytest.mark.parametrize("g, phi", [(0.02, 0.0), (0.0, 0.02), (0.015, 0.011), (0.1, 0.05)])
def test_iq_imbalance_of_known_epsilon_gives_its_image(g, phi):
    expected = A.iq_image_ratio_db(g, phi)
    # a tone: the image at the mirrored bin, exactly
    x = tone(1000.0, 30)
    y = x.real + 1j * (1 + g) * (x.imag * np.cos(phi) + x.real * np.sin(phi))
    p = A.coherent_profile(y)[0, 0]
    assert 10 * np.log10(p[N - 30] / p[30]) == pytest.approx(expected, abs=0.01)   # Hann sidelobes
    # white noise: the blind (circularity) estimate (256 loops: 65536 samples per channel, so that the
    # estimate's own noise, ~1 / sqrt(n) on |E[y^2]| / E[|y|^2], stays well under a -40 dB image)
    rng = np.random.default_rng(1)
    x = 100.0 * (rng.normal(size=(256, T, R, N)) + 1j * rng.normal(size=(256, T, R, N)))
    y = x.real + 1j * (1 + g) * (x.imag * np.cos(phi) + x.real * np.sin(phi))
    assert A.image_level_db(y) == pytest.approx(expected, abs=1.0)


def test_range_peaks_counts_the_strong_local_maxima():
    x = tone(1000.0, 20) + tone(500.0, 60) + tone(300.0, 90, 1.0) + tone(0.05, 110) + noise(1.0)
    assert A.range_peaks(x) == 3


def test_samples_leaves_out_the_tail():
    x = tone(100.0, 20).copy()
    x[..., -3:] = 30000.0
    assert A.dc_offset(x, samples=N - 3) < 2.0 and A.dc_offset(x) > 300.0   # 3 x 30000 / 256 = 352
