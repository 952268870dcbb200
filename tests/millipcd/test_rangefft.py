"""The one range FFT (millipcd.rangefft) against known answers, and its torch version against it."""

import numpy as np
import pytest
import torch

from millipcd.imaging.range import range_fft, torch_range_spectrum
from millipcd.rangefft import range_axis, range_spectrum
from millipcd.radar import IWR6843ISK

N = 256


def tone(k: float, amplitude: float = 1.0, n: int = N) -> np.ndarray:
    """complex128 [n]: amplitude * exp(j 2 pi k n / N), a tone at bin k."""
    return amplitude * np.exp(2j * np.pi * k * np.arange(n) / n)


@pytest.mark.parametrize("window", ["hann", "hamming", "blackman", "rect"])
@pytest.mark.parametrize("pad", [1, 4])
def test_a_tone_at_an_integer_bin_reads_its_amplitude_in_units_of_full_scale(window, pad):
    k, a, fs = 37, 3000.0, 2.0 ** 15
    prof = range_spectrum(tone(k, a), window, pad, full_scale=fs)
    assert prof.shape == (N * pad,) and int(np.argmax(np.abs(prof))) == k * pad
    assert prof[k * pad] == pytest.approx(a / fs, rel=1e-12)       # the window sum cancels: exactly A / FS


def test_remove_dc_takes_the_offset_out_of_bin_zero_only():
    x = tone(20) + 5.0
    assert abs(range_spectrum(x, "rect")[0]) == pytest.approx(5.0)
    clean = range_spectrum(x, "rect", remove_dc=True)
    assert abs(clean[0]) < 1e-12 and clean[20] == pytest.approx(1.0)


def test_centring_gives_the_main_lobe_of_a_fractional_tone_one_phase():
    # a tone between bins, phase 0.7 rad at the middle sample n = (N-1)/2: without centring its bins carry the
    # ramp exp(-j 2 pi k (N-1) / (2 M)) (module); centred, each main-lobe bin has the phase 0.7 rad
    f, phase = 40.3, 0.7
    x = tone(f) * np.exp(1j * (phase - 2 * np.pi * f * (N - 1) / 2 / N))
    lobe = range_spectrum(x, "hann", pad=4, centre=True)[158:165]   # bins 39.5 .. 41.0 around 40.3 * 4 = 161.2
    np.testing.assert_allclose(np.angle(lobe), phase, atol=1e-9)
    raw = range_spectrum(x, "hann", pad=4)[158:165]
    assert np.ptp(np.unwrap(np.angle(raw))) > 2.0                   # 6 steps of pi (N-1) / M = 0.78 rad


@pytest.mark.parametrize("centre", [False, True])
def test_torch_and_numpy_agree_to_float32_rounding(centre):
    rng = np.random.default_rng(1)
    x = (tone(61, 2.0) + 0.1 * (rng.normal(size=(3, N)) + 1j * rng.normal(size=(3, N)))).astype(np.complex64)
    want = range_spectrum(x, "hann", 2, remove_dc=True, centre=centre)
    got32 = torch_range_spectrum(torch.as_tensor(x), "hann", 2, remove_dc=True, centre=centre)
    assert got32.dtype == torch.complex64 and int(np.argmax(np.abs(got32[0].numpy()))) == 122
    np.testing.assert_allclose(got32.numpy(), want, rtol=0, atol=2e-7 * np.abs(want).max())
    got64 = torch_range_spectrum(torch.as_tensor(x).to(torch.complex128), "hann", 2, remove_dc=True, centre=centre)
    np.testing.assert_allclose(got64.numpy(), want, rtol=0, atol=1e-13 * np.abs(want).max())


def test_range_fft_gives_the_same_profile_for_numpy_and_torch_input():
    x = tone(50).astype(np.complex64)
    prof_np, ranges = range_fft(x, IWR6843ISK, pad=2)
    prof_t, ranges_t = range_fft(torch.as_tensor(x), IWR6843ISK, pad=2)
    assert prof_np.dtype == np.complex64 and np.array_equal(ranges, ranges_t)
    np.testing.assert_allclose(prof_t.numpy(), prof_np, rtol=0, atol=2e-7)
    assert ranges[100] == pytest.approx(range_axis(IWR6843ISK)[50]) and abs(prof_np[100]) == pytest.approx(1, rel=1e-6)
